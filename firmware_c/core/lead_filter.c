#include "lead_filter.h"

#include <math.h>
#include <stddef.h>

#include "fh_err.h"

int lead_filter_init(struct lead_filter_state *st, const struct lead_filter_config *cfg)
{
    if (st == NULL || cfg == NULL || !isfinite(cfg->period_s) || !isfinite(cfg->gain) ||
        !isfinite(cfg->corner_rad_per_s) || !(cfg->period_s > 0.0f)) {
        return FH_ERR_INVAL;
    }
    const float w_ts = cfg->corner_rad_per_s * cfg->period_s;
    if (!(cfg->gain > 0.0f) || !(w_ts >= LEAD_W_TS_MIN) || !(w_ts < LEAD_W_TS_MAX)) {
        return FH_ERR_RANGE;
    }
    const float k = 2.0f / cfg->period_s;
    const float w = cfg->corner_rad_per_s;
    const float d0 = k + w;
    st->b0 = (cfg->gain * k + w) / d0;
    st->a1 = (w - k) / d0;
    /* b1 from the rounded b0, a1 so that the DC gain is exactly 1. */
    st->b1 = (1.0f + st->a1) - st->b0;
    lead_filter_reset(st);
    return FH_OK;
}

void lead_filter_reset(struct lead_filter_state *st)
{
    st->s1 = 0.0f;
}

float lead_filter_step(struct lead_filter_state *st, float x)
{
    const float y = st->b0 * x + st->s1;
    st->s1 = st->b1 * x - st->a1 * y;
    return y;
}
