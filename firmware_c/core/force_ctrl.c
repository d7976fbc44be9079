#include "force_ctrl.h"

#include <math.h>
#include <stddef.h>

#include "fh_err.h"

int force_ctrl_init(struct force_ctrl_state *st, const struct force_ctrl_config *cfg)
{
    if (st == NULL || cfg == NULL || !isfinite(cfg->force_gain_per_kg) ||
        !isfinite(cfg->mass_dob_kg) || !isfinite(cfg->kt_dob_n_per_a) || !isfinite(cfg->i_max_a)) {
        return FH_ERR_INVAL;
    }
    if (!(cfg->force_gain_per_kg >= 0.0f) || !(cfg->mass_dob_kg > 0.0f) ||
        !(cfg->kt_dob_n_per_a > 0.0f) || !(cfg->i_max_a >= 0.0f)) {
        return FH_ERR_RANGE;
    }
    force_ctrl_reset(st);
    return FH_OK;
}

void force_ctrl_reset(struct force_ctrl_state *st)
{
    st->acc_ref_m_per_s2 = 0.0f;
    st->i_ref_a = 0.0f;
    st->saturated = false;
}

float force_ctrl_step(struct force_ctrl_state *st, const struct force_ctrl_config *cfg,
                      float force_cmd_n, float force_hat_n, float dist_hat_n)
{
    st->acc_ref_m_per_s2 = cfg->force_gain_per_kg * (force_cmd_n - force_hat_n);
    float i = (cfg->mass_dob_kg * st->acc_ref_m_per_s2 + dist_hat_n) / cfg->kt_dob_n_per_a;
    /* NaN passes through unclipped so that the caller sees it and faults. */
    st->saturated = false;
    if (i > cfg->i_max_a) {
        i = cfg->i_max_a;
        st->saturated = true;
    } else if (i < -cfg->i_max_a) {
        i = -cfg->i_max_a;
        st->saturated = true;
    }
    st->i_ref_a = i;
    return i;
}
