#include "dob.h"

#include <math.h>
#include <stddef.h>

#include "fh_err.h"

int dob_init(struct dob_state *st, const struct dob_config *cfg)
{
    if (st == NULL || cfg == NULL || !isfinite(cfg->kt_n_per_a) || !isfinite(cfg->mass_kg)) {
        return FH_ERR_INVAL;
    }
    if (!(cfg->kt_n_per_a > 0.0f) || !(cfg->mass_kg > 0.0f)) {
        return FH_ERR_RANGE;
    }
    int err = qfilter_design_lowpass2(&st->q_cur, cfg->g_rad_per_s, cfg->period_s);
    if (err == FH_OK) {
        err = qfilter_design_accel2(&st->q_pos, cfg->g_rad_per_s, cfg->period_s);
    }
    if (err != FH_OK) {
        return err;
    }
    dob_reset(st);
    return FH_OK;
}

void dob_reset(struct dob_state *st)
{
    qfilter_reset(&st->cur);
    qfilter_reset(&st->pos);
    st->dist_hat_n = 0.0f;
}

float dob_step(struct dob_state *st, const struct dob_config *cfg, float pos_m, float i_prev_a)
{
    const float thrust_n = cfg->kt_n_per_a * qfilter_step(&st->cur, &st->q_cur, i_prev_a);
    const float inertial_n = cfg->mass_kg * qfilter_step(&st->pos, &st->q_pos, pos_m);
    st->dist_hat_n = thrust_n - inertial_n;
    return st->dist_hat_n;
}
