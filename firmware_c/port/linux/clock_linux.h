/* forcehil port/linux: CLOCK_MONOTONIC as a hal_clock. */
#ifndef FH_CLOCK_LINUX_H
#define FH_CLOCK_LINUX_H

#include "hal.h"

void clock_linux_init(struct hal_clock *clk);

#endif
