/*
 * lead_filter: (a s + w)/(s + w) by Tustin against the continuous filter.
 * (a) |H_d(e^{jwT})| and phase equal H_c(jw'), w' = (2/T) tan(wT/2), to float
 *     coefficient rounding, and differ from H_c(jw) by no more than that warping;
 *     w up to 0.2 * Nyquist.
 * (b) step: y_c(t) = 1 + (a - 1) e^{-wt} at t = (k + 1/2) T (the trapezoidal rule's
 *     half-sample shift of a sampled step); the residual from the pole warping is
 *     |a - 1| (wT)^2 / 8 to leading order (measured 0.115..0.125 |a - 1| (wT)^2), plus
 *     float rounding of the recursion, ~ 4 eps / (wT) near z = 1.
 */
#include <complex.h>
#include <float.h>
#include <math.h>

#include "fh_err.h"
#include "fh_test.h"
#include "lead_filter.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef double complex cplx;

static void check(double a, double w, double T)
{
    const struct lead_filter_config cfg = { .period_s = (float)T, .gain = (float)a,
                                            .corner_rad_per_s = (float)w };
    struct lead_filter_state st;
    CHECK_EQ_INT(lead_filter_init(&st, &cfg), FH_OK);
    const double w_max = 0.2 * M_PI / T;
    for (int i = 0; i <= 60; i++) {
        const double wf = w * 0.01 * pow(w_max / (w * 0.01), i / 60.0);
        const double ww = (2.0 / T) * tan(wf * T / 2.0);
        const cplx zi = cexp(-I * wf * T);
        const cplx num = st.b0 + st.b1 * zi, den = 1.0 + st.a1 * zi;
        const cplx hd = num / den;
        const cplx cw = (a * I * ww + w) / (I * ww + w);
        const cplx cc = (a * I * wf + w) / (I * wf + w);
        const double tol = FLT_EPSILON * ((fabs(st.b0) + fabs(st.b1)) / cabs(num) +
                                          (1.0 + fabs(st.a1)) / cabs(den)) +
                           2.0 * FLT_EPSILON * (1.0 + fabs(st.a1)) / (1.0 + st.a1);
        CHECK_NEAR(log(cabs(hd)), log(cabs(cw)), tol);
        CHECK_NEAR(carg(hd), carg(cw), tol);
        CHECK(fabs(log(cabs(hd)) - log(cabs(cc))) <= fabs(log(cabs(cw)) - log(cabs(cc))) + tol);
        CHECK(fabs(carg(hd) - carg(cc)) <= fabs(carg(cw) - carg(cc)) + tol);
    }
    const double tol = fabs(a - 1.0) * (w * T) * (w * T) / 8.0 * 1.05 + 4.0 * FLT_EPSILON / (w * T);
    double worst = 0.0;
    const int n = (int)(10.0 / (w * T));
    for (int k = 0; k < n; k++) {
        const double y = lead_filter_step(&st, 1.0f);
        const double yc = 1.0 + (a - 1.0) * exp(-w * (k + 0.5) * T);
        worst = fmax(worst, fabs(y - yc));
    }
    CHECK(worst <= tol);
    printf("  a=%g w=%g Ts=%g: step max err %.3g (tol %.3g)\n", a, w, T, worst, tol);
}

int main(void)
{
    const double periods[2] = { 100e-6, 55.6e-6 };
    for (int i = 0; i < 2; i++) {
        check(1.25, 30.14, periods[i]);   /* eq. (21) */
        check(1.25, 1000.0, periods[i]);
        check(0.5, 2000.0, periods[i]);
    }
    struct lead_filter_state st;
    struct lead_filter_config cfg = { .period_s = 1e-4f, .gain = 1.25f, .corner_rad_per_s = 0.5f };
    CHECK_EQ_INT(lead_filter_init(&st, &cfg), FH_ERR_RANGE);   /* w Ts = 5e-5 < 1e-4 */
    cfg.corner_rad_per_s = 20000.0f;
    CHECK_EQ_INT(lead_filter_init(&st, &cfg), FH_ERR_RANGE);
    cfg.corner_rad_per_s = 30.14f;
    cfg.gain = 0.0f;
    CHECK_EQ_INT(lead_filter_init(&st, &cfg), FH_ERR_RANGE);
    CHECK_EQ_INT(lead_filter_init(NULL, &cfg), FH_ERR_INVAL);
    return fh_test_done("test_lead_filter");
}
