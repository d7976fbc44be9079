/*
 * qfilter: the discrete Q filters against their continuous counterparts.
 *
 * Method: Tustin (bilinear, no prewarp), s = (2/T)(1 - z^-1)/(1 + z^-1). Tustin maps
 * the continuous response at the warped frequency w' = (2/T) tan(wT/2) onto w, so
 *   (a) frequency response: H_d(e^{jwT}) == H_c(jw') up to float coefficient rounding,
 *       and |ln|H_d| - ln|H_c(jw)|| and |arg H_d - arg H_c(jw)| are bounded by the
 *       warping itself, |ln|H_c(jw')| - ln|H_c(jw)|| (resp. the phase difference), plus
 *       the coefficient-rounding bound eps * sum|coeff| / |polynomial| (computed; for the
 *       low-pass also the exact-DC normalization, eps sum|a| / |1 + a1 + a2|).
 *       Checked for w up to max(g, 0.2 * Nyquist).
 *   (b) step response: the trapezoidal rule sees a sampled step as a step T/2 earlier,
 *       so y_k is compared with y_c((k + 1/2) T); the residual comes from the pole
 *       warping g' = (2/T) atanh(gT/2) = g (1 + (gT)^2/12 + ...) and the initial sample,
 *       and is about 0.1 (gT)^2 (measured 0.097..0.11 for gT = 0.05..0.15); tolerance
 *       (gT)^2 / 8. For g^2 s^2/(s+g)^2, a parabola x = t^2/2 (no discontinuity, so no
 *       shift) gives the acceleration-step response; residual ~0.04 (gT)^2, tolerance
 *       (gT)^2 / 20. Plus 1e-5 for float arithmetic over the run.
 * At Ts = 100 us and 55.6 us, g = 1000 and 1500 rad/s.
 */
#include <complex.h>
#include <float.h>
#include <math.h>

#include "fh_err.h"
#include "fh_test.h"
#include "qfilter.h"

typedef double complex cplx;

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static cplx hc_lowpass(double g, double w)
{
    const cplx s = I * w;
    return g * g / ((s + g) * (s + g));
}

static cplx hc_accel(double g, double w)
{
    const cplx s = I * w;
    return g * g * s * s / ((s + g) * (s + g));
}

/* H_d and the rounding bound from the float coefficients. */
static cplx hd(const struct qfilter_coeffs *c, double w, double T, double *tol_log)
{
    const cplx zi = cexp(-I * w * T);   /* z^-1 */
    cplx num = c->b0 + c->b1 * zi + c->b2 * zi * zi;
    const double num_abs = fabs(c->b0) + fabs(c->b1) + fabs(c->b2);
    if (c->diff_input) {
        num *= (1.0 - zi);
    }
    const cplx den = 1.0 + c->a1 * zi + c->a2 * zi * zi;
    const double den_abs = 1.0 + fabs(c->a1) + fabs(c->a2);
    double diff_gain = c->diff_input ? cabs(1.0 - zi) : 1.0;
    *tol_log = FLT_EPSILON * (num_abs * diff_gain / cabs(num) + den_abs / cabs(den)) + 1e-12;
    if (!c->diff_input) {
        /* the low-pass numerator is taken from the rounded 1 + a1 + a2 (exact DC gain):
         * its relative error is eps sum|a| / |1 + a1 + a2| at every frequency */
        *tol_log += 2.0 * FLT_EPSILON * den_abs / fabs(1.0 + c->a1 + c->a2);
    }
    return num / den;
}

static double wrap_pi(double a)
{
    while (a > M_PI) a -= 2 * M_PI;
    while (a < -M_PI) a += 2 * M_PI;
    return a;
}

static void check_freq(const struct qfilter_coeffs *c, cplx (*hc)(double, double), double g,
                       double T, const char *what)
{
    const double w_nyq = M_PI / T;
    const double w_max = fmax(g, 0.2 * w_nyq);
    double worst_warp = 0.0;
    for (int i = 0; i <= 60; i++) {
        const double w = g * 0.01 * pow(w_max / (g * 0.01), i / 60.0);
        const double ww = (2.0 / T) * tan(w * T / 2.0);
        double tol_round;
        const cplx d = hd(c, w, T, &tol_round);
        const cplx cw = hc(g, ww);
        const cplx cc = hc(g, w);
        /* (1) exactly the warped continuous response */
        CHECK_NEAR(log(cabs(d)), log(cabs(cw)), tol_round);
        CHECK_NEAR(wrap_pi(carg(d) - carg(cw)), 0.0, tol_round);
        /* (2) within the warping of the unwarped continuous response */
        const double warp_mag = fabs(log(cabs(cw)) - log(cabs(cc)));
        const double warp_ph = fabs(wrap_pi(carg(cw) - carg(cc)));
        CHECK(fabs(log(cabs(d)) - log(cabs(cc))) <= warp_mag + tol_round);
        CHECK(fabs(wrap_pi(carg(d) - carg(cc))) <= warp_ph + tol_round);
        worst_warp = fmax(worst_warp, warp_mag);
    }
    printf("  %s g=%g Ts=%g: |H| warping up to %.2f %% at w=%.0f rad/s\n", what, g, T,
           100.0 * (exp(worst_warp) - 1.0), w_max);
}

static void check_step(double g, double Ts)
{
    struct qfilter_coeffs c;
    struct qfilter_state st;
    CHECK_EQ_INT(qfilter_design_lowpass2(&c, (float)g, (float)Ts), FH_OK);
    qfilter_reset(&st);
    const double tol = (g * Ts) * (g * Ts) / 8.0 + 1e-5;
    double worst = 0.0;
    const int n = (int)(20.0 / (g * Ts));
    for (int k = 0; k < n; k++) {
        const double y = qfilter_step(&st, &c, 1.0f);
        const double t = (k + 0.5) * Ts;
        const double yc = 1.0 - exp(-g * t) * (1.0 + g * t);
        worst = fmax(worst, fabs(y - yc));
        if (fabs(y - yc) > tol) {
            CHECK_NEAR(y, yc, tol);
            break;
        }
    }
    CHECK(worst <= tol);
    printf("  lowpass step g=%g Ts=%g: max err %.3g (tol %.3g)\n", g, Ts, worst, tol);

    CHECK_EQ_INT(qfilter_design_accel2(&c, (float)g, (float)Ts), FH_OK);
    qfilter_reset(&st);
    const double tol2 = (g * Ts) * (g * Ts) / 20.0 + 1e-5;
    worst = 0.0;
    for (int k = 0; k < n; k++) {
        const double t = k * Ts;
        const double y = qfilter_step(&st, &c, (float)(0.5 * t * t));
        const double yc = 1.0 - exp(-g * t) * (1.0 + g * t);
        worst = fmax(worst, fabs(y - yc));
    }
    CHECK(worst <= tol2);
    printf("  accel parabola g=%g Ts=%g: max err %.3g (tol %.3g)\n", g, Ts, worst, tol2);
}

/* The differenced realization must equal the plain biquad of the same H(z). */
static void check_diff_form(void)
{
    const float g = 1500.0f, T = 1e-4f;
    struct qfilter_coeffs cd, cp;
    struct qfilter_state sd, sp;
    CHECK_EQ_INT(qfilter_design_accel2(&cd, g, T), FH_OK);
    CHECK_EQ_INT(qfilter_design_tustin(&cp, g * g, 0, 0, 1, 2 * g, g * g, T), FH_OK);
    qfilter_reset(&sd);
    qfilter_reset(&sp);
    double worst = 0.0;
    for (int k = 0; k < 2000; k++) {
        const float x = 1e-4f * sinf(0.003f * (float)k) + 2e-6f * (float)(k % 7);
        worst = fmax(worst, fabs((double)qfilter_step(&sd, &cd, x) - qfilter_step(&sp, &cp, x)));
    }
    CHECK(worst < 1e-2);   /* both float; the plain form is the noisy one */
    /* A constant offset is invisible to the differenced form: exactly 0 after start-up. */
    qfilter_reset(&sd);
    float y = 0.0f;
    for (int k = 0; k < 20000; k++) {
        y = qfilter_step(&sd, &cd, 0.25f);
    }
    CHECK(fabs(y) < 1e-6f);
}

static void check_validation(void)
{
    struct qfilter_coeffs c;
    CHECK_EQ_INT(qfilter_design_lowpass2(&c, 10000.0f, 1e-4f), FH_ERR_RANGE);   /* g Ts = 1 */
    CHECK_EQ_INT(qfilter_design_lowpass2(&c, 50.0f, 1e-4f), FH_ERR_RANGE);      /* 0.005 */
    CHECK_EQ_INT(qfilter_design_accel2(&c, 20000.0f, 1e-4f), FH_ERR_RANGE);
    CHECK_EQ_INT(qfilter_design_lowpass2(&c, NAN, 1e-4f), FH_ERR_INVAL);
    CHECK_EQ_INT(qfilter_design_lowpass2(&c, 1500.0f, 0.0f), FH_ERR_INVAL);
    CHECK_EQ_INT(qfilter_design_lowpass2(NULL, 1500.0f, 1e-4f), FH_ERR_INVAL);
    CHECK_EQ_INT(qfilter_design_tustin(&c, 0, 0, 1, 0, 0, 0, 1e-4f), FH_ERR_INVAL);
    /* DC gain of the low-pass is exactly 1 in the float coefficients */
    CHECK_EQ_INT(qfilter_design_lowpass2(&c, 1000.0f, 1e-4f), FH_OK);
    CHECK(c.b0 + c.b1 + c.b2 == 1.0f + c.a1 + c.a2);
}

int main(void)
{
    const double periods[2] = { 100e-6, 55.6e-6 };
    const double gs[2] = { 1000.0, 1500.0 };
    for (int i = 0; i < 2; i++) {
        for (int j = 0; j < 2; j++) {
            struct qfilter_coeffs c;
            CHECK_EQ_INT(qfilter_design_lowpass2(&c, (float)gs[j], (float)periods[i]), FH_OK);
            check_freq(&c, hc_lowpass, gs[j], periods[i], "lowpass");
            CHECK_EQ_INT(qfilter_design_accel2(&c, (float)gs[j], (float)periods[i]), FH_OK);
            check_freq(&c, hc_accel, gs[j], periods[i], "accel  ");
            check_step(gs[j], periods[i]);
        }
    }
    check_diff_form();
    check_validation();
    return fh_test_done("test_qfilter");
}
