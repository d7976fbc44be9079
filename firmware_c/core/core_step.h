/*
 * forcehil core: one control tick (DOB + RFOB + force control), see README for the law.
 * Input: x_k, the position relative to the one latched at enable, and F_cmd.
 * u_{k-1}, the saturated reference of the previous tick, is kept here (0 after reset).
 */
#ifndef FH_CORE_STEP_H
#define FH_CORE_STEP_H

#include <stdbool.h>

#include "dob.h"
#include "force_ctrl.h"
#include "rfob.h"

/* Physical parameters, named as in protocols/params.toml. */
struct core_config {
    float period_s;
    float kt_dob_n_per_a;
    float mass_dob_kg;
    float kt_rfob_n_per_a;
    float mass_rfob_kg;
    float g_dob_rad_per_s;
    float g_rfob_rad_per_s;
    float force_gain_per_kg;
    bool lead_enabled;
    float lead_gain;
    float lead_corner_rad_per_s;
    float i_max_a;
};

struct core_state {
    struct dob_config dob_cfg;
    struct rfob_config rfob_cfg;
    struct force_ctrl_config fc_cfg;
    struct dob_state dob;
    struct rfob_state rfob;
    struct force_ctrl_state fc;
    float i_prev_a;   /* u_{k-1} */
};

/**
 * Validate, design all filters, reset.
 * @retval 0 ready
 * @retval FH_ERR_INVAL NULL pointer or non-finite value
 * @retval FH_ERR_RANGE a parameter or a product such as g * period_s out of its limits;
 *         core_config_problem() says which
 */
int core_init(struct core_state *st, const struct core_config *cfg);

/**
 * @return NULL if core_init would accept cfg, else a static sentence naming the
 *         parameter(s) and the limit, for the operator.
 */
const char *core_config_problem(const struct core_config *cfg);

/** Zero all filter states and u_{k-1}. */
void core_reset(struct core_state *st);

/**
 * One tick.
 * @return i_ref_a (saturated to +-i_max_a, st->fc.saturated says so). Not finite if the
 *         numbers blew up: the caller must fault (NUMERIC) and send 0.
 */
float core_step(struct core_state *st, float pos_m, float force_cmd_n);

#endif
