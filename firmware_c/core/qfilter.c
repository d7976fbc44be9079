#include "qfilter.h"

#include <math.h>
#include <stddef.h>

#include "fh_err.h"

int qfilter_design_tustin(struct qfilter_coeffs *c, float B2, float B1, float B0,
                          float A2, float A1, float A0, float period_s)
{
    if (c == NULL || !(period_s > 0.0f) || !isfinite(period_s)) {
        return FH_ERR_INVAL;
    }
    const float k = 2.0f / period_s;
    const float k2 = k * k;
    const float n0 = B2 * k2 + B1 * k + B0;
    const float n1 = 2.0f * (B0 - B2 * k2);
    const float n2 = B2 * k2 - B1 * k + B0;
    const float d0 = A2 * k2 + A1 * k + A0;
    const float d1 = 2.0f * (A0 - A2 * k2);
    const float d2 = A2 * k2 - A1 * k + A0;
    if (!isfinite(d0) || d0 == 0.0f || !isfinite(n0) || !isfinite(n1) || !isfinite(n2)) {
        return FH_ERR_INVAL;
    }
    c->b0 = n0 / d0;
    c->b1 = n1 / d0;
    c->b2 = n2 / d0;
    c->a1 = d1 / d0;
    c->a2 = d2 / d0;
    c->diff_input = false;
    return FH_OK;
}

static int check_g_ts(float g_rad_per_s, float period_s)
{
    if (!isfinite(g_rad_per_s) || !isfinite(period_s) || !(period_s > 0.0f)) {
        return FH_ERR_INVAL;
    }
    const float g_ts = g_rad_per_s * period_s;
    if (!(g_ts >= QFILTER_G_TS_MIN) || !(g_ts < QFILTER_G_TS_MAX)) {
        return FH_ERR_RANGE;
    }
    return FH_OK;
}

int qfilter_design_lowpass2(struct qfilter_coeffs *c, float g_rad_per_s, float period_s)
{
    if (c == NULL) {
        return FH_ERR_INVAL;
    }
    int err = check_g_ts(g_rad_per_s, period_s);
    if (err != FH_OK) {
        return err;
    }
    err = qfilter_design_tustin(c, 0.0f, 0.0f, g_rad_per_s * g_rad_per_s, 1.0f,
                                2.0f * g_rad_per_s, g_rad_per_s * g_rad_per_s, period_s);
    if (err != FH_OK) {
        return err;
    }
    /* The Tustin numerator is k (1 + z^-1)^2. Taking k from the rounded denominator
     * makes sum(b) == 1 + a1 + a2 exactly: the Q filter passes the steady current
     * unchanged, which the force accuracy F_res = (Kt/Ktn) F_cmd depends on. */
    const float k = (1.0f + c->a1 + c->a2) * 0.25f;
    c->b0 = k;
    c->b1 = 2.0f * k;
    c->b2 = k;
    return FH_OK;
}

int qfilter_design_accel2(struct qfilter_coeffs *c, float g_rad_per_s, float period_s)
{
    if (c == NULL) {
        return FH_ERR_INVAL;
    }
    int err = check_g_ts(g_rad_per_s, period_s);
    if (err != FH_OK) {
        return err;
    }
    const float g2 = g_rad_per_s * g_rad_per_s;
    err = qfilter_design_tustin(c, g2, 0.0f, 0.0f, 1.0f, 2.0f * g_rad_per_s, g2, period_s);
    if (err != FH_OK) {
        return err;
    }
    /* Numerator is b0 (1 - z^-1)^2: keep one (1 - z^-1) as the input difference. */
    c->b1 = -c->b0;
    c->b2 = 0.0f;
    c->diff_input = true;
    return FH_OK;
}

void qfilter_reset(struct qfilter_state *st)
{
    st->s1 = 0.0f;
    st->s2 = 0.0f;
    st->x_prev = 0.0f;
}

float qfilter_step(struct qfilter_state *st, const struct qfilter_coeffs *c, float x)
{
    float in = x;
    if (c->diff_input) {
        /* Before the first sample the input is taken as 0, like the plain form. */
        in = x - st->x_prev;
        st->x_prev = x;
    }
    const float y = c->b0 * in + st->s1;
    st->s1 = c->b1 * in - c->a1 * y + st->s2;
    st->s2 = c->b2 * in - c->a2 * y;
    return y;
}
