/*
 * forcehil core: disturbance observer (Fig. 1, Q filter of eq. 9).
 *   d_hat_k = Ktn Q[u_{k-1}] - Mn Q s^2 [x_k],  Q = g^2 / (s + g)^2
 * The current path takes the previous tick's reference: that is the current the plant
 * held over the last interval, and it keeps the loop free of an algebraic loop.
 */
#ifndef FH_DOB_H
#define FH_DOB_H

#include "qfilter.h"

struct dob_config {
    float period_s;
    float kt_n_per_a;     /* Ktn_dob */
    float mass_kg;        /* Mn_dob */
    float g_rad_per_s;    /* g_dob */
};

struct dob_state {
    struct qfilter_coeffs q_cur, q_pos;
    struct qfilter_state cur, pos;
    float dist_hat_n;     /* last estimate, for telemetry */
};

/**
 * @retval 0 ready (state reset)
 * @retval FH_ERR_INVAL NULL pointer or non-finite value
 * @retval FH_ERR_RANGE kt or mass <= 0, or g * period_s outside the Q filter limits
 */
int dob_init(struct dob_state *st, const struct dob_config *cfg);

void dob_reset(struct dob_state *st);

/** @return d_hat in N; pos_m relative to the latched position, i_prev_a = u_{k-1}. */
float dob_step(struct dob_state *st, const struct dob_config *cfg, float pos_m, float i_prev_a);

#endif
