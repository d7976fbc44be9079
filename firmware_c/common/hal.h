/*
 * forcehil port: the small HAL a drive port implements (CAN, clock, flash, reset).
 * One ops struct per device; each op takes the port's ctx first, so a binary can have
 * several buses. Mandatory ops are marked; a NULL optional op makes its wrapper return
 * FH_ERR_NOT_SUPPORTED. app/ talks to the hardware only through the wrappers below.
 */
#ifndef FH_HAL_H
#define FH_HAL_H

#include <stddef.h>
#include <stdint.h>

#include "fh_can_frame.h"
#include "fh_err.h"

struct hal_can_ops {
    /* mandatory: queue one frame; 0, FH_ERR_FULL (tx queue full) or FH_ERR_IO */
    int (*send)(void *ctx, const struct fh_can_frame *frame);
    /* optional: wait up to timeout_us for one frame; 0, FH_ERR_TIMEOUT or FH_ERR_IO */
    int (*recv)(void *ctx, struct fh_can_frame *frame, uint32_t timeout_us);
};

struct hal_clock_ops {
    /* mandatory: monotonic time in ns */
    uint64_t (*now_ns)(void *ctx);
};

struct hal_flash_ops {
    /* all optional */
    int (*erase)(void *ctx, uint32_t offset, uint32_t len);
    int (*write)(void *ctx, uint32_t offset, const void *data, uint32_t len);
    int (*read)(void *ctx, uint32_t offset, void *data, uint32_t len);
};

struct hal_reset_ops {
    /* optional: does not return on success */
    int (*reset)(void *ctx);
};

struct hal_can { const struct hal_can_ops *ops; void *ctx; };
struct hal_clock { const struct hal_clock_ops *ops; void *ctx; };
struct hal_flash { const struct hal_flash_ops *ops; void *ctx; };
struct hal_reset { const struct hal_reset_ops *ops; void *ctx; };

/**
 * @retval 0 queued
 * @retval FH_ERR_INVAL NULL device or frame, or dlc > 8
 * @retval FH_ERR_NOT_SUPPORTED the port has no send op
 * @retval FH_ERR_FULL the transmit queue is full (frame dropped)
 * @retval FH_ERR_IO the device failed
 */
static inline int hal_can_send(const struct hal_can *can, const struct fh_can_frame *frame)
{
    if (can == NULL || can->ops == NULL || frame == NULL || frame->dlc > FH_CAN_MAX_DLC) {
        return FH_ERR_INVAL;
    }
    if (can->ops->send == NULL) {
        return FH_ERR_NOT_SUPPORTED;
    }
    return can->ops->send(can->ctx, frame);
}

/**
 * @retval 0 *frame filled
 * @retval FH_ERR_INVAL NULL device or frame
 * @retval FH_ERR_NOT_SUPPORTED the port has no recv op
 * @retval FH_ERR_TIMEOUT nothing within timeout_us
 * @retval FH_ERR_IO the device failed
 */
static inline int hal_can_recv(const struct hal_can *can, struct fh_can_frame *frame,
                               uint32_t timeout_us)
{
    if (can == NULL || can->ops == NULL || frame == NULL) {
        return FH_ERR_INVAL;
    }
    if (can->ops->recv == NULL) {
        return FH_ERR_NOT_SUPPORTED;
    }
    return can->ops->recv(can->ctx, frame, timeout_us);
}

/**
 * @retval 0 *now_ns set
 * @retval FH_ERR_INVAL NULL argument
 * @retval FH_ERR_NOT_SUPPORTED no now_ns op
 */
static inline int hal_clock_now_ns(const struct hal_clock *clk, uint64_t *now_ns)
{
    if (clk == NULL || clk->ops == NULL || now_ns == NULL) {
        return FH_ERR_INVAL;
    }
    if (clk->ops->now_ns == NULL) {
        return FH_ERR_NOT_SUPPORTED;
    }
    *now_ns = clk->ops->now_ns(clk->ctx);
    return FH_OK;
}

/** @retval 0 done @retval FH_ERR_INVAL NULL device @retval FH_ERR_NOT_SUPPORTED no op
 *  @retval other the port's negative code */
static inline int hal_flash_erase(const struct hal_flash *fl, uint32_t offset, uint32_t len)
{
    if (fl == NULL || fl->ops == NULL) {
        return FH_ERR_INVAL;
    }
    return fl->ops->erase == NULL ? FH_ERR_NOT_SUPPORTED : fl->ops->erase(fl->ctx, offset, len);
}

/** @retval 0 done @retval FH_ERR_INVAL NULL argument @retval FH_ERR_NOT_SUPPORTED no op
 *  @retval other the port's negative code */
static inline int hal_flash_write(const struct hal_flash *fl, uint32_t offset, const void *data,
                                  uint32_t len)
{
    if (fl == NULL || fl->ops == NULL || data == NULL) {
        return FH_ERR_INVAL;
    }
    return fl->ops->write == NULL ? FH_ERR_NOT_SUPPORTED : fl->ops->write(fl->ctx, offset, data, len);
}

/** @retval 0 done @retval FH_ERR_INVAL NULL argument @retval FH_ERR_NOT_SUPPORTED no op
 *  @retval other the port's negative code */
static inline int hal_flash_read(const struct hal_flash *fl, uint32_t offset, void *data,
                                 uint32_t len)
{
    if (fl == NULL || fl->ops == NULL || data == NULL) {
        return FH_ERR_INVAL;
    }
    return fl->ops->read == NULL ? FH_ERR_NOT_SUPPORTED : fl->ops->read(fl->ctx, offset, data, len);
}

/** @retval FH_ERR_INVAL NULL device @retval FH_ERR_NOT_SUPPORTED no op
 *  @retval other the port's negative code (on success it does not return) */
static inline int hal_reset(const struct hal_reset *rs)
{
    if (rs == NULL || rs->ops == NULL) {
        return FH_ERR_INVAL;
    }
    return rs->ops->reset == NULL ? FH_ERR_NOT_SUPPORTED : rs->ops->reset(rs->ctx);
}

#endif
