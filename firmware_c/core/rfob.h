/*
 * forcehil core: reaction force observer (Q filter of eq. 10, optional lead of eq. 21).
 *   F_hat_k = Lead[ Ktn Q[u_{k-1}] - Mn Q s^2 [x_k] ],  Q = g^2 / (s + g)^2
 * Lead = (a s + w) / (s + w) when lead_enabled, identity otherwise.
 */
#ifndef FH_RFOB_H
#define FH_RFOB_H

#include <stdbool.h>

#include "lead_filter.h"
#include "qfilter.h"

struct rfob_config {
    float period_s;
    float kt_n_per_a;     /* Ktn_rfob */
    float mass_kg;        /* Mn_rfob; 0 is allowed (pure thrust estimate) */
    float g_rad_per_s;    /* g_rfob */
    bool lead_enabled;
    float lead_gain;
    float lead_corner_rad_per_s;
};

struct rfob_state {
    struct qfilter_coeffs q_cur, q_pos;
    struct qfilter_state cur, pos;
    struct lead_filter_state lead;
    float force_hat_n;
};

/**
 * @retval 0 ready (state reset)
 * @retval FH_ERR_INVAL NULL pointer or non-finite value
 * @retval FH_ERR_RANGE kt <= 0, mass < 0, g * period_s outside the Q filter limits, or
 *         (lead enabled) lead gain/corner outside the lead filter limits
 */
int rfob_init(struct rfob_state *st, const struct rfob_config *cfg);

void rfob_reset(struct rfob_state *st);

/** @return F_hat in N (reaction force of the environment, positive pushing back). */
float rfob_step(struct rfob_state *st, const struct rfob_config *cfg, float pos_m, float i_prev_a);

#endif
