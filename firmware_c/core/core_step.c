#include "core_step.h"

#include <math.h>
#include <stddef.h>

#include "fh_err.h"

static void split_config(struct core_state *st, const struct core_config *cfg)
{
    st->dob_cfg = (struct dob_config){
        .period_s = cfg->period_s,
        .kt_n_per_a = cfg->kt_dob_n_per_a,
        .mass_kg = cfg->mass_dob_kg,
        .g_rad_per_s = cfg->g_dob_rad_per_s,
    };
    st->rfob_cfg = (struct rfob_config){
        .period_s = cfg->period_s,
        .kt_n_per_a = cfg->kt_rfob_n_per_a,
        .mass_kg = cfg->mass_rfob_kg,
        .g_rad_per_s = cfg->g_rfob_rad_per_s,
        .lead_enabled = cfg->lead_enabled,
        .lead_gain = cfg->lead_gain,
        .lead_corner_rad_per_s = cfg->lead_corner_rad_per_s,
    };
    st->fc_cfg = (struct force_ctrl_config){
        .force_gain_per_kg = cfg->force_gain_per_kg,
        .mass_dob_kg = cfg->mass_dob_kg,
        .kt_dob_n_per_a = cfg->kt_dob_n_per_a,
        .i_max_a = cfg->i_max_a,
    };
}

static bool g_ts_ok(float g, float period_s)
{
    const float g_ts = g * period_s;
    return g_ts >= QFILTER_G_TS_MIN && g_ts < QFILTER_G_TS_MAX;
}

const char *core_config_problem(const struct core_config *cfg)
{
    if (cfg == NULL) {
        return "no configuration";
    }
    if (!(cfg->period_s > 0.0f) || !isfinite(cfg->period_s)) {
        return "period_s must be > 0";
    }
    if (!g_ts_ok(cfg->g_dob_rad_per_s, cfg->period_s)) {
        return "g_dob_rad_per_s * period_s must be in [0.01, 1) (cut-off below 1/Ts)";
    }
    if (!g_ts_ok(cfg->g_rfob_rad_per_s, cfg->period_s)) {
        return "g_rfob_rad_per_s * period_s must be in [0.01, 1) (cut-off below 1/Ts)";
    }
    if (!(cfg->kt_dob_n_per_a > 0.0f) || !(cfg->mass_dob_kg > 0.0f)) {
        return "kt_dob_n_per_a and mass_dob_kg must be > 0";
    }
    if (!(cfg->kt_rfob_n_per_a > 0.0f) || !(cfg->mass_rfob_kg >= 0.0f)) {
        return "kt_rfob_n_per_a must be > 0 and mass_rfob_kg >= 0";
    }
    if (!(cfg->force_gain_per_kg >= 0.0f) || !(cfg->i_max_a >= 0.0f)) {
        return "force_gain_per_kg and i_max_a must be >= 0";
    }
    if (cfg->lead_enabled) {
        const float w_ts = cfg->lead_corner_rad_per_s * cfg->period_s;
        if (!(w_ts >= LEAD_W_TS_MIN) || !(w_ts < LEAD_W_TS_MAX)) {
            return "lead_corner_rad_per_s * period_s must be in [1e-4, 1)";
        }
        if (!(cfg->lead_gain > 0.0f)) {
            return "lead_gain must be > 0";
        }
    }
    return NULL;
}

int core_init(struct core_state *st, const struct core_config *cfg)
{
    if (st == NULL || cfg == NULL) {
        return FH_ERR_INVAL;
    }
    if (core_config_problem(cfg) != NULL) {
        return FH_ERR_RANGE;
    }
    split_config(st, cfg);
    int err = dob_init(&st->dob, &st->dob_cfg);
    if (err == FH_OK) {
        err = rfob_init(&st->rfob, &st->rfob_cfg);
    }
    if (err == FH_OK) {
        err = force_ctrl_init(&st->fc, &st->fc_cfg);
    }
    if (err != FH_OK) {
        return err;
    }
    st->i_prev_a = 0.0f;
    return FH_OK;
}

void core_reset(struct core_state *st)
{
    dob_reset(&st->dob);
    rfob_reset(&st->rfob);
    force_ctrl_reset(&st->fc);
    st->i_prev_a = 0.0f;
}

float core_step(struct core_state *st, float pos_m, float force_cmd_n)
{
    const float d_hat = dob_step(&st->dob, &st->dob_cfg, pos_m, st->i_prev_a);
    const float f_hat = rfob_step(&st->rfob, &st->rfob_cfg, pos_m, st->i_prev_a);
    const float i_ref = force_ctrl_step(&st->fc, &st->fc_cfg, force_cmd_n, f_hat, d_hat);
    st->i_prev_a = i_ref;
    return i_ref;
}
