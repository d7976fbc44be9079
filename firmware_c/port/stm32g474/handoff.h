/*
 * forcehil port/stm32g474: what the bootloader tells the application, in the first
 * BOARD_HANDOFF_SIZE bytes of RAM (neither image's start-up code touches them). A reset
 * that did not pass through the bootloader leaves no valid record, and the application
 * then takes itself as confirmed-not-trial only if the trailer says so (boot_slot_state).
 */
#ifndef FH_STM32G474_HANDOFF_H
#define FH_STM32G474_HANDOFF_H

#include <stdint.h>

#include "board.h"

#define HANDOFF_MAGIC 0x46484244u   /* "FHBD" */

struct handoff {
    uint32_t magic;
    int32_t slot;       /* 0 or 1 */
    uint32_t trial;     /* 1: booted on trial, confirm after the self-test */
    uint32_t check;     /* ~(magic ^ slot ^ trial) */
};

_Static_assert(sizeof(struct handoff) <= BOARD_HANDOFF_SIZE, "handoff area");

#define HANDOFF ((volatile struct handoff *)(uintptr_t)BOARD_RAM_BASE)

static inline void handoff_write(int32_t slot, uint32_t trial)
{
    HANDOFF->magic = HANDOFF_MAGIC;
    HANDOFF->slot = slot;
    HANDOFF->trial = trial;
    HANDOFF->check = ~(HANDOFF_MAGIC ^ (uint32_t)slot ^ trial);
}

/** @return 1 and *slot, *trial if a valid record is there (it is consumed), else 0 */
static inline int handoff_take(int32_t *slot, uint32_t *trial)
{
    const uint32_t m = HANDOFF->magic, t = HANDOFF->trial, c = HANDOFF->check;
    const int32_t s = HANDOFF->slot;
    HANDOFF->magic = 0u;
    if (m != HANDOFF_MAGIC || c != ~(m ^ (uint32_t)s ^ t) || (s != 0 && s != 1)) {
        return 0;
    }
    *slot = s;
    *trial = t;
    return 1;
}

#endif
