#include "can_fake.h"

#include <string.h>

#include "fh_err.h"

static int fake_send(void *ctx, const struct fh_can_frame *frame)
{
    struct can_fake *fake = ctx;
    if (fake->send_result != 0) {
        return fake->send_result;
    }
    fake->sent[fake->sent_total % CAN_FAKE_SENT_MAX] = *frame;
    fake->sent_total++;
    if (fake->sent_total - fake->sent_read > CAN_FAKE_SENT_MAX) {
        fake->sent_read = fake->sent_total - CAN_FAKE_SENT_MAX;  /* oldest overwritten */
    }
    return FH_OK;
}

static int fake_recv(void *ctx, struct fh_can_frame *frame, uint32_t timeout_us)
{
    (void)timeout_us;   /* simulated time: never waits */
    struct can_fake *fake = ctx;
    if (fake->rx_count == 0u) {
        return FH_ERR_TIMEOUT;
    }
    *frame = fake->rx[fake->rx_head];
    fake->rx_head = (fake->rx_head + 1u) % CAN_FAKE_RX_MAX;
    fake->rx_count--;
    return FH_OK;
}

static const struct hal_can_ops fake_can_ops = { .send = fake_send, .recv = fake_recv };

static uint64_t fake_now_ns(void *ctx)
{
    struct clock_fake *clk = ctx;
    const uint64_t t = clk->now_ns;
    clk->now_ns += clk->auto_step_ns;
    return t;
}

static const struct hal_clock_ops fake_clock_ops = { .now_ns = fake_now_ns };

void can_fake_init(struct can_fake *fake, struct hal_can *can)
{
    memset(fake, 0, sizeof *fake);
    can->ops = &fake_can_ops;
    can->ctx = fake;
}

void clock_fake_init(struct clock_fake *clk, struct hal_clock *hal, uint64_t start_ns)
{
    clk->now_ns = start_ns;
    clk->auto_step_ns = 0u;
    hal->ops = &fake_clock_ops;
    hal->ctx = clk;
}

int can_fake_push_rx(struct can_fake *fake, const struct fh_can_frame *frame)
{
    if (fake->rx_count == CAN_FAKE_RX_MAX) {
        return FH_ERR_FULL;
    }
    fake->rx[(fake->rx_head + fake->rx_count) % CAN_FAKE_RX_MAX] = *frame;
    fake->rx_count++;
    return FH_OK;
}

int can_fake_take(struct can_fake *fake, struct fh_can_frame *frame)
{
    if (fake->sent_read == fake->sent_total) {
        return FH_ERR_TIMEOUT;
    }
    *frame = fake->sent[fake->sent_read % CAN_FAKE_SENT_MAX];
    fake->sent_read++;
    return FH_OK;
}

size_t can_fake_pending(const struct can_fake *fake)
{
    return fake->sent_total - fake->sent_read;
}
