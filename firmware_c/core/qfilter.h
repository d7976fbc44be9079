/*
 * forcehil core: generic biquad in transposed direct form II, designed by the Tustin
 * (bilinear, no prewarp) transform of continuous coefficients.
 */
#ifndef FH_QFILTER_H
#define FH_QFILTER_H

#include <stdbool.h>

/* Limits on g * Ts for the second-order Q filters. Above 1 the Tustin map is far from
 * the continuous filter; below 0.01 the float TDF-II rounding, which grows like
 * 1 / (g Ts)^2 near the double pole at z = 1, exceeds about 1e-3 of the output. */
#define QFILTER_G_TS_MIN 0.01f
#define QFILTER_G_TS_MAX 1.0f

/*
 * H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2).
 * With diff_input set, the filter is fed the first difference of its input and its b
 * are those of H(z) / (1 - z^-1): same transfer function, but the large coefficients
 * of a pseudo-differentiator never multiply the absolute input (float cancellation).
 */
struct qfilter_coeffs {
    float b0, b1, b2;
    float a1, a2;
    bool diff_input;
};

struct qfilter_state {
    float s1, s2;     /* TDF-II delay states */
    float x_prev;     /* previous input, for diff_input */
};

/**
 * Tustin design of (B2 s^2 + B1 s + B0) / (A2 s^2 + A1 s + A0), s = (2/Ts)(1-z^-1)/(1+z^-1).
 * @retval 0 designed
 * @retval FH_ERR_INVAL NULL coeffs, period_s <= 0 or not finite, or a degenerate denominator
 */
int qfilter_design_tustin(struct qfilter_coeffs *c, float B2, float B1, float B0,
                          float A2, float A1, float A0, float period_s);

/**
 * g^2 / (s + g)^2 (eq. 9, 10), DC gain made exact from the rounded denominator.
 * @retval 0 designed
 * @retval FH_ERR_INVAL NULL coeffs or non-finite argument
 * @retval FH_ERR_RANGE g * period_s outside [QFILTER_G_TS_MIN, QFILTER_G_TS_MAX)
 */
int qfilter_design_lowpass2(struct qfilter_coeffs *c, float g_rad_per_s, float period_s);

/**
 * g^2 s^2 / (s + g)^2, the proper pseudo second derivative, as a diff_input filter.
 * @retval 0 designed
 * @retval FH_ERR_INVAL NULL coeffs or non-finite argument
 * @retval FH_ERR_RANGE g * period_s outside [QFILTER_G_TS_MIN, QFILTER_G_TS_MAX)
 */
int qfilter_design_accel2(struct qfilter_coeffs *c, float g_rad_per_s, float period_s);

/** Zero state; the first input after reset is taken as the start (x_{-1} = 0). */
void qfilter_reset(struct qfilter_state *st);

/** One sample. */
float qfilter_step(struct qfilter_state *st, const struct qfilter_coeffs *c, float x);

#endif
