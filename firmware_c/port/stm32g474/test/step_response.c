/*
 * The float32 control core's step responses, printed as bit patterns, for the host and
 * the target builds to be compared (compare_step.py): a 0.1 N force step on the Table 1
 * plant (Kt 15 N/A, M 1 kg, an object of 400 N/m and 10.8 N s/m) at Ts = 100 us without
 * and with the phase-lead filter, and at Ts = 55.6 us with it. The plant is integrated in
 * double (10 Euler sub-steps a tick): IEEE arithmetic on both sides, software on the M4.
 * Each line: config tick i_ref force_hat dist_hat (float32 bits, hex).
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "core_step.h"

#define TICKS 1000
#define SUB 10

static uint32_t bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static int run(int id, float ts, int lead, float mass_rfob)
{
    const struct core_config cfg = {
        .period_s = ts, .kt_dob_n_per_a = 15.0f, .mass_dob_kg = 1.0f,
        .kt_rfob_n_per_a = 15.0f, .mass_rfob_kg = mass_rfob,
        .g_dob_rad_per_s = 1500.0f, .g_rfob_rad_per_s = 1000.0f, .force_gain_per_kg = 1.5f,
        .lead_enabled = lead != 0, .lead_gain = 1.25f, .lead_corner_rad_per_s = 30.14f,
        .i_max_a = 10.0f,
    };
    struct core_state st;
    if (core_init(&st, &cfg) != 0) {
        printf("config %d rejected: %s\n", id, core_config_problem(&cfg));
        return 1;
    }
    double x = 0.0, v = 0.0;
    const double h = (double)ts / SUB;
    for (int k = 0; k < TICKS; k++) {
        const float i = core_step(&st, (float)x, 0.1f);
        printf("%d %d %08lx %08lx %08lx\n", id, k, (unsigned long)bits(i),
               (unsigned long)bits(st.rfob.force_hat_n), (unsigned long)bits(st.dob.dist_hat_n));
        for (int n = 0; n < SUB; n++) {
            const double f_env = x > 0.0 ? 400.0 * x + 10.8 * v : 0.0;
            const double a = (15.0 * (double)i - f_env) / 1.0;
            x += h * v;
            v += h * a;
        }
    }
    return 0;
}

int main(void)
{
    int rc = run(0, 1e-4f, 0, 1.0f);
    rc |= run(1, 1e-4f, 1, 1.0f);
    rc |= run(2, 55.6e-6f, 1, 0.85f);
    return rc;
}
