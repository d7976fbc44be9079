#define _POSIX_C_SOURCE 200809L
#include <time.h>

#include "clock_linux.h"

static uint64_t linux_now_ns(void *ctx)
{
    (void)ctx;
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

static const struct hal_clock_ops linux_clock_ops = { .now_ns = linux_now_ns };

void clock_linux_init(struct hal_clock *clk)
{
    clk->ops = &linux_clock_ops;
    clk->ctx = NULL;
}
