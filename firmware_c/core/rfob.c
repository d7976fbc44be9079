#include "rfob.h"

#include <math.h>
#include <stddef.h>

#include "fh_err.h"

int rfob_init(struct rfob_state *st, const struct rfob_config *cfg)
{
    if (st == NULL || cfg == NULL || !isfinite(cfg->kt_n_per_a) || !isfinite(cfg->mass_kg)) {
        return FH_ERR_INVAL;
    }
    if (!(cfg->kt_n_per_a > 0.0f) || !(cfg->mass_kg >= 0.0f)) {
        return FH_ERR_RANGE;
    }
    int err = qfilter_design_lowpass2(&st->q_cur, cfg->g_rad_per_s, cfg->period_s);
    if (err == FH_OK) {
        err = qfilter_design_accel2(&st->q_pos, cfg->g_rad_per_s, cfg->period_s);
    }
    if (err == FH_OK && cfg->lead_enabled) {
        const struct lead_filter_config lc = {
            .period_s = cfg->period_s,
            .gain = cfg->lead_gain,
            .corner_rad_per_s = cfg->lead_corner_rad_per_s,
        };
        err = lead_filter_init(&st->lead, &lc);
    }
    if (err != FH_OK) {
        return err;
    }
    rfob_reset(st);
    return FH_OK;
}

void rfob_reset(struct rfob_state *st)
{
    qfilter_reset(&st->cur);
    qfilter_reset(&st->pos);
    lead_filter_reset(&st->lead);
    st->force_hat_n = 0.0f;
}

float rfob_step(struct rfob_state *st, const struct rfob_config *cfg, float pos_m, float i_prev_a)
{
    const float thrust_n = cfg->kt_n_per_a * qfilter_step(&st->cur, &st->q_cur, i_prev_a);
    const float inertial_n = cfg->mass_kg * qfilter_step(&st->pos, &st->q_pos, pos_m);
    float f = thrust_n - inertial_n;
    if (cfg->lead_enabled) {
        f = lead_filter_step(&st->lead, f);
    }
    st->force_hat_n = f;
    return f;
}
