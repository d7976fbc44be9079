/*
 * dob: d_hat = Ktn Q[u_{k-1}] - Mn Q s^2 [x] against an exactly known plant.
 * Plant from rest at t = 0: M x'' = Kt u - F_d with constant u and F_d, so x = a t^2/2,
 * a = (Kt u - F_d)/M, sampled exactly. With nominal = true parameters both paths are
 * Q-filtered steps, d_hat -> F_d; the transient is compared with the continuous
 *   d(t) = Ktn u y(t - T/2 - T) - Mn a y(t),  y(t) = 1 - e^{-gt}(1 + gt)
 * (current path: the step enters at k = 1, one tick late, and a sampled step acts
 * half a sample early; the position parabola needs no shift), tolerance from the Tustin residuals of
 * test_qfilter: Ktn |u| (gT)^2/8 + Mn |a| (gT)^2/20 (+ float).
 */
#include <float.h>
#include <math.h>

#include "dob.h"
#include "fh_err.h"
#include "fh_test.h"

static double ystep(double g, double t)
{
    return t <= 0.0 ? 0.0 : 1.0 - exp(-g * t) * (1.0 + g * t);
}

static void run(double g, double T)
{
    const double kt = 15.0, m = 1.0, u = 0.007, fd = 0.1;
    const double a = (kt * u - fd) / m;
    const struct dob_config cfg = { .period_s = (float)T, .kt_n_per_a = (float)kt,
                                    .mass_kg = (float)m, .g_rad_per_s = (float)g };
    struct dob_state st;
    CHECK_EQ_INT(dob_init(&st, &cfg), FH_OK);
    const double gt2 = (g * T) * (g * T);
    const double tol = kt * u * gt2 / 8.0 + m * fabs(a) * gt2 / 20.0 + 1e-5;
    double worst = 0.0, d = 0.0;
    const int n = (int)(30.0 / (g * T));
    for (int k = 0; k < n; k++) {
        const double t = k * T;
        const float u_prev = k == 0 ? 0.0f : (float)u;
        d = dob_step(&st, &cfg, (float)(0.5 * a * t * t), u_prev);
        const double dc = kt * u * ystep(g, t - 0.5 * T) - m * a * ystep(g, t);
        worst = fmax(worst, fabs(d - dc));
    }
    CHECK(worst <= tol);
    /* float position: ulp(x) through the g^2 gain of Q s^2 bounds the estimate's noise */
    const double x_max = 0.5 * fabs(a) * (n * T) * (n * T);
    CHECK_NEAR(d, fd, 1e-4 * fd + 4.0 * m * g * g * x_max * FLT_EPSILON);
    CHECK_NEAR(st.dist_hat_n, d, 0.0);
    printf("  g=%g Ts=%g: transient max err %.3g N (tol %.3g), final %.7f N (F_d %.3f)\n", g, T,
           worst, tol, d, fd);
    dob_reset(&st);
    CHECK(st.dist_hat_n == 0.0f);
    CHECK(dob_step(&st, &cfg, 0.0f, 0.0f) == 0.0f);
}

int main(void)
{
    run(1500.0, 100e-6);
    run(1500.0, 55.6e-6);
    run(1000.0, 100e-6);
    struct dob_state st;
    struct dob_config cfg = { .period_s = 1e-4f, .kt_n_per_a = 15.0f, .mass_kg = 1.0f,
                              .g_rad_per_s = 1e4f };
    CHECK_EQ_INT(dob_init(&st, &cfg), FH_ERR_RANGE);   /* g >= 1/Ts */
    cfg.g_rad_per_s = 1500.0f;
    cfg.mass_kg = 0.0f;
    CHECK_EQ_INT(dob_init(&st, &cfg), FH_ERR_RANGE);
    cfg.mass_kg = NAN;
    CHECK_EQ_INT(dob_init(&st, &cfg), FH_ERR_INVAL);
    CHECK_EQ_INT(dob_init(&st, NULL), FH_ERR_INVAL);
    return fh_test_done("test_dob");
}
