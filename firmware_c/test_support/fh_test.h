/* forcehil tests: a minimal assert layer. Each test binary prints one line per check
 * failure and a summary line, and returns non-zero on any failure. */
#ifndef FH_TEST_H
#define FH_TEST_H

#include <math.h>
#include <stdio.h>

static int fh_test_failures;
static int fh_test_checks;

#define CHECK(cond)                                                                  \
    do {                                                                             \
        fh_test_checks++;                                                            \
        if (!(cond)) {                                                               \
            fh_test_failures++;                                                      \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                   \
        }                                                                            \
    } while (0)

#define CHECK_EQ_INT(a, b)                                                           \
    do {                                                                             \
        fh_test_checks++;                                                            \
        long long fh_a_ = (long long)(a), fh_b_ = (long long)(b);                    \
        if (fh_a_ != fh_b_) {                                                        \
            fh_test_failures++;                                                      \
            printf("FAIL %s:%d: %s == %s (%lld != %lld)\n", __FILE__, __LINE__, #a,  \
                   #b, fh_a_, fh_b_);                                                \
        }                                                                            \
    } while (0)

#define CHECK_NEAR(a, b, tol)                                                        \
    do {                                                                             \
        fh_test_checks++;                                                            \
        double fh_a_ = (double)(a), fh_b_ = (double)(b), fh_t_ = (double)(tol);      \
        if (!(fabs(fh_a_ - fh_b_) <= fh_t_)) {                                       \
            fh_test_failures++;                                                      \
            printf("FAIL %s:%d: %s ~ %s (%.9g vs %.9g, |d| %.3g > tol %.3g)\n",      \
                   __FILE__, __LINE__, #a, #b, fh_a_, fh_b_, fabs(fh_a_ - fh_b_),    \
                   fh_t_);                                                           \
        }                                                                            \
    } while (0)

static inline int fh_test_done(const char *name)
{
    printf("%s: %s (%d checks, %d failed)\n", name, fh_test_failures ? "FAIL" : "ok",
           fh_test_checks, fh_test_failures);
    return fh_test_failures ? 1 : 0;
}

#endif
