/*
 * forcehil port/fake: in-memory CAN and a settable clock, for unit tests.
 * Sent frames go to a ring (the newest CAN_FAKE_SENT_MAX kept); frames to receive are
 * queued by the test. The clock returns now_ns plus auto_step_ns per read, so a test
 * can make the control step take measurable time.
 */
#ifndef FH_CAN_FAKE_H
#define FH_CAN_FAKE_H

#include <stddef.h>
#include <stdint.h>

#include "hal.h"

#define CAN_FAKE_SENT_MAX 256u
#define CAN_FAKE_RX_MAX 64u

struct can_fake {
    struct fh_can_frame sent[CAN_FAKE_SENT_MAX];
    size_t sent_total;     /* frames ever sent; ring index = n % CAN_FAKE_SENT_MAX */
    size_t sent_read;      /* frames already taken by can_fake_take() */
    struct fh_can_frame rx[CAN_FAKE_RX_MAX];
    size_t rx_head, rx_count;
    int send_result;       /* non-zero: send fails with this code (frame dropped) */
};

struct clock_fake {
    uint64_t now_ns;
    uint64_t auto_step_ns;
};

void can_fake_init(struct can_fake *fake, struct hal_can *can);
void clock_fake_init(struct clock_fake *clk, struct hal_clock *hal, uint64_t start_ns);

/**
 * Queue a frame for recv.
 * @retval 0 queued
 * @retval FH_ERR_FULL the receive queue is full
 */
int can_fake_push_rx(struct can_fake *fake, const struct fh_can_frame *frame);

/**
 * Take the oldest sent frame not yet taken.
 * @retval 0 *frame filled
 * @retval FH_ERR_TIMEOUT nothing left
 */
int can_fake_take(struct can_fake *fake, struct fh_can_frame *frame);

/** Frames sent and not yet taken. */
size_t can_fake_pending(const struct can_fake *fake);

#endif
