/* forcehil core: first-order phase lead (a s + w) / (s + w) of eq. (21), Tustin. */
#ifndef FH_LEAD_FILTER_H
#define FH_LEAD_FILTER_H

/* w * Ts limits: above 1 Tustin is far off; below 1e-4 the pole sits within a few
 * float ulps of z = 1. */
#define LEAD_W_TS_MIN 1.0e-4f
#define LEAD_W_TS_MAX 1.0f

struct lead_filter_config {
    float period_s;
    float gain;               /* a: high-frequency gain (1.25 in eq. 21) */
    float corner_rad_per_s;   /* w (30.14 rad/s in eq. 21) */
};

struct lead_filter_state {
    float b0, b1, a1;  /* designed at init */
    float s1;
};

/**
 * Design and reset.
 * @retval 0 ready
 * @retval FH_ERR_INVAL NULL pointer or non-finite value
 * @retval FH_ERR_RANGE gain <= 0, or corner * period_s outside [LEAD_W_TS_MIN, LEAD_W_TS_MAX)
 */
int lead_filter_init(struct lead_filter_state *st, const struct lead_filter_config *cfg);

void lead_filter_reset(struct lead_filter_state *st);

float lead_filter_step(struct lead_filter_state *st, float x);

#endif
