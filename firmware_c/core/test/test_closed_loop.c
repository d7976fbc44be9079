/*
 * core_step against an ideal plant simulated here (Table 1 of the paper):
 *   M x'' = Kt i - (K_env x + D_env x'),  i held over each tick (zero-order hold),
 * integrated with RK4 at 50 sub-steps per tick in double, applied as the one affine map
 * those sub-steps make of a tick (below). Parameters: Kt 15 N/A, M 1 kg,
 * environment 400 N/m + 10.8 N s/m, Cf 1.5, g_dob 1500, g_rfob 1000 rad/s, Ts 100 us,
 * F_cmd 0.1 N. The steady state of eqs. (5)-(7) is F_res = (Kt / Ktn_rfob) F_cmd,
 * independent of the nominal masses; checked within 0.1 % after 2 s for
 * Ktn_rfob / Kt = 0.8, 1.0, 1.2 (x Mn_rfob / M = 0.8, 1.0, 1.2), lead filter off and on.
 */
#include <math.h>

#include "core_step.h"
#include "fh_err.h"
#include "fh_test.h"

#define KT 15.0
#define MASS 1.0
#define K_ENV 400.0
#define D_ENV 10.8
#define TS 1e-4
#define F_CMD 0.1
#define SUB 50

struct plant { double x, v; };

static void deriv(const double *s, double i, double *ds)
{
    ds[0] = s[1];
    ds[1] = (KT * i - (K_ENV * s[0] + D_ENV * s[1])) / MASS;
}

static void plant_step(struct plant *p, double i)
{
    const double h = TS / SUB;
    for (int n = 0; n < SUB; n++) {
        double s[2] = { p->x, p->v }, k1[2], k2[2], k3[2], k4[2], t[2];
        deriv(s, i, k1);
        for (int j = 0; j < 2; j++) t[j] = s[j] + 0.5 * h * k1[j];
        deriv(t, i, k2);
        for (int j = 0; j < 2; j++) t[j] = s[j] + 0.5 * h * k2[j];
        deriv(t, i, k3);
        for (int j = 0; j < 2; j++) t[j] = s[j] + h * k3[j];
        deriv(t, i, k4);
        p->x += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]);
        p->v += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]);
    }
}

/* The plant is linear and i is constant over a tick, so the 50 RK4 sub-steps of a tick
 * are one affine map s' = P s + q i, whatever s and i. Found once by stepping the basis,
 * it is the same integration at 6 multiply-adds a tick: on the Cortex-M4F under QEMU
 * double is software, and stepping every tick took two minutes there. */
struct tick_map { double p[2][2], q[2]; };

static struct tick_map tick_map(void)
{
    struct tick_map m;
    struct plant e0 = { 1.0, 0.0 }, e1 = { 0.0, 1.0 }, u = { 0.0, 0.0 };
    plant_step(&e0, 0.0);
    plant_step(&e1, 0.0);
    plant_step(&u, 1.0);
    m.p[0][0] = e0.x; m.p[1][0] = e0.v;
    m.p[0][1] = e1.x; m.p[1][1] = e1.v;
    m.q[0] = u.x; m.q[1] = u.v;
    return m;
}

static void plant_tick(const struct tick_map *m, struct plant *p, double i)
{
    const double x = m->p[0][0] * p->x + m->p[0][1] * p->v + m->q[0] * i;
    const double v = m->p[1][0] * p->x + m->p[1][1] * p->v + m->q[1] * i;
    p->x = x;
    p->v = v;
}

/* the map is the sub-steps: a tick from a state off the basis, both ways */
static void check_tick_map(const struct tick_map *m)
{
    struct plant a = { 2.5e-4, -0.03 }, b = a;
    plant_step(&a, 0.7);
    plant_tick(m, &b, 0.7);
    CHECK_NEAR(b.x, a.x, 1e-12 * fabs(a.x));
    CHECK_NEAR(b.v, a.v, 1e-12 * fabs(a.v));
}

static struct core_config table1(double kt_ratio, double m_ratio, bool lead)
{
    return (struct core_config){
        .period_s = (float)TS,
        .kt_dob_n_per_a = 15.0f,
        .mass_dob_kg = 1.0f,
        .kt_rfob_n_per_a = (float)(KT * kt_ratio),
        .mass_rfob_kg = (float)(MASS * m_ratio),
        .g_dob_rad_per_s = 1500.0f,
        .g_rfob_rad_per_s = 1000.0f,
        .force_gain_per_kg = 1.5f,
        .lead_enabled = lead,
        .lead_gain = 1.25f,
        .lead_corner_rad_per_s = 30.14f,
        .i_max_a = 10.0f,
    };
}

static void run(const struct tick_map *m, double kt_ratio, double m_ratio, bool lead)
{
    const struct core_config cfg = table1(kt_ratio, m_ratio, lead);
    struct core_state st;
    CHECK_EQ_INT(core_init(&st, &cfg), FH_OK);
    struct plant p = { 0.0, 0.0 };
    const int n = (int)(2.0 / TS);
    double f_res = 0.0, f_peak = 0.0;
    bool finite = true;
    for (int k = 0; k < n; k++) {
        /* x_k sampled at t_k, then u_k held over [t_k, t_k+1) */
        const float i = core_step(&st, (float)p.x, (float)F_CMD);
        finite = finite && isfinite(i);
        plant_tick(m, &p, (double)i);
        f_res = K_ENV * p.x + D_ENV * p.v;
        f_peak = fmax(f_peak, f_res);
    }
    const double expect = KT / (KT * kt_ratio) * F_CMD;
    CHECK(finite);
    CHECK_NEAR(f_res, expect, 1e-3 * expect);
    /* the observer itself converges to the command */
    CHECK_NEAR(st.rfob.force_hat_n, F_CMD, 1e-3 * F_CMD);
    printf("  Ktn/Kt=%.1f Mn/M=%.1f lead=%d: F_res=%.7f N expect %.7f (err %+.4f %%), "
           "peak %.4f N\n", kt_ratio, m_ratio, lead, f_res, expect,
           100.0 * (f_res - expect) / expect, f_peak);
}

int main(void)
{
    const double ratios[3] = { 0.8, 1.0, 1.2 };
    const struct tick_map m = tick_map();
    check_tick_map(&m);
    for (int lead = 0; lead <= 1; lead++) {
        for (int a = 0; a < 3; a++) {
            for (int b = 0; b < 3; b++) {
                run(&m, ratios[a], ratios[b], lead != 0);
            }
        }
    }
    return fh_test_done("test_closed_loop");
}
