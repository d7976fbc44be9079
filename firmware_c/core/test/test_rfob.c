/*
 * rfob: F_hat = Lead[Ktn Q[u_{k-1}] - Mn Q s^2 [x]], plant as in test_dob (an external
 * force F_e on a free mass, M x'' = Kt u - F_e, from rest).
 * - lead off: transient against the continuous Q-filtered steps, Tustin tolerance as in
 *   test_dob; F_hat -> F_e.
 * - lead on: the static gain of (a s + w)/(s + w) is 1, so F_hat -> F_e as well
 *   (within 1e-4 after 12 lead time constants); and its high-frequency gain a shows as
 *   an initial overshoot toward a F_e.
 * - nominal Kt off by 20 %: F_hat -> (Ktn/Kt) thrust - inertia, the paper's eq. (5) bias.
 */
#include <float.h>
#include <math.h>

#include "fh_err.h"
#include "fh_test.h"
#include "rfob.h"

static double ystep(double g, double t)
{
    return t <= 0.0 ? 0.0 : 1.0 - exp(-g * t) * (1.0 + g * t);
}

static struct rfob_config config(double T, double ktn, bool lead)
{
    return (struct rfob_config){ .period_s = (float)T, .kt_n_per_a = (float)ktn,
                                 .mass_kg = 1.0f, .g_rad_per_s = 1000.0f,
                                 .lead_enabled = lead, .lead_gain = 1.25f,
                                 .lead_corner_rad_per_s = 30.14f };
}

static void run(double T, double ktn, bool lead)
{
    const double kt = 15.0, m = 1.0, g = 1000.0, u = 0.007, fe = 0.1;
    const double a = (kt * u - fe) / m;
    const struct rfob_config cfg = config(T, ktn, lead);
    struct rfob_state st;
    CHECK_EQ_INT(rfob_init(&st, &cfg), FH_OK);
    const double gt2 = (g * T) * (g * T);
    const double tol = ktn * u * gt2 / 8.0 + m * fabs(a) * gt2 / 20.0 + 1e-5;
    double worst = 0.0, f = 0.0, peak = 0.0;
    const double t_end = lead ? 12.0 / 30.14 : 30.0 / g;
    const int n = (int)(t_end / T);
    for (int k = 0; k < n; k++) {
        const double t = k * T;
        f = rfob_step(&st, &cfg, (float)(0.5 * a * t * t), k == 0 ? 0.0f : (float)u);
        peak = fmax(peak, f);
        if (!lead) {
            const double fc = ktn * u * ystep(g, t - 0.5 * T) - m * a * ystep(g, t);
            worst = fmax(worst, fabs(f - fc));
        }
    }
    const double expect = ktn * u - m * a;
    /* float position: ulp(x) through the g^2 gain of Q s^2 bounds the estimate's noise */
    const double x_max = 0.5 * fabs(a) * t_end * t_end;
    CHECK_NEAR(f, expect, 1e-4 * fabs(expect) + 4.0 * m * g * g * x_max * FLT_EPSILON);
    if (!lead) {
        CHECK(worst <= tol);
    } else {
        CHECK(peak > 1.2 * expect);   /* the lead's high-frequency gain a = 1.25 */
    }
    printf("  Ts=%g Ktn=%g lead=%d: final %.7f N (expect %.7f), transient err %.3g (tol %.3g), "
           "peak %.4f\n", T, ktn, lead, f, expect, worst, tol, peak);
}

int main(void)
{
    run(100e-6, 15.0, false);
    run(55.6e-6, 15.0, false);
    run(100e-6, 12.0, false);
    run(100e-6, 15.0, true);
    run(55.6e-6, 15.0, true);
    struct rfob_state st;
    struct rfob_config cfg = config(1e-4, 15.0, true);
    cfg.lead_corner_rad_per_s = 0.5f;
    CHECK_EQ_INT(rfob_init(&st, &cfg), FH_ERR_RANGE);
    cfg.lead_enabled = false;   /* lead limits only matter when it is on */
    CHECK_EQ_INT(rfob_init(&st, &cfg), FH_OK);
    cfg.mass_kg = 0.0f;         /* Mn_rfob = 0 is allowed */
    CHECK_EQ_INT(rfob_init(&st, &cfg), FH_OK);
    cfg.kt_n_per_a = 0.0f;
    CHECK_EQ_INT(rfob_init(&st, &cfg), FH_ERR_RANGE);
    return fh_test_done("test_rfob");
}
