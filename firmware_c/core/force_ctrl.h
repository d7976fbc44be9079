/*
 * forcehil core: force controller and DOB-based acceleration control.
 *   a_ref = Cf (F_cmd - F_hat);  i_ref = (Mn_dob a_ref + d_hat) / Ktn_dob, saturated.
 */
#ifndef FH_FORCE_CTRL_H
#define FH_FORCE_CTRL_H

#include <stdbool.h>

struct force_ctrl_config {
    float force_gain_per_kg;  /* Cf */
    float mass_dob_kg;        /* Mn_dob */
    float kt_dob_n_per_a;     /* Ktn_dob */
    float i_max_a;
};

struct force_ctrl_state {
    float acc_ref_m_per_s2;
    float i_ref_a;            /* after saturation */
    bool saturated;
};

/**
 * @retval 0 ready (state reset)
 * @retval FH_ERR_INVAL NULL pointer or non-finite value
 * @retval FH_ERR_RANGE Cf < 0, mass or kt <= 0, i_max < 0
 */
int force_ctrl_init(struct force_ctrl_state *st, const struct force_ctrl_config *cfg);

void force_ctrl_reset(struct force_ctrl_state *st);

/** @return the saturated current reference; st->saturated says whether it was clipped. */
float force_ctrl_step(struct force_ctrl_state *st, const struct force_ctrl_config *cfg,
                      float force_cmd_n, float force_hat_n, float dist_hat_n);

#endif
