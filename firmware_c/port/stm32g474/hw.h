/*
 * forcehil port/stm32g474: the part's drivers behind common/hal.h. One instance each
 * (the part has one CAN used here, one flash), state in the structs the caller owns.
 */
#ifndef FH_STM32G474_HW_H
#define FH_STM32G474_HW_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"

/* Clocks (170 MHz from HSI16 through the PLL), flash wait states, the DWT cycle counter. */
void hw_clock_init(void);

/* hal_clock: nanoseconds from DWT CYCCNT, extended to 64 bits. Must be read at least once
 * per 2^32 cycles (25 s at 170 MHz): the tick timer does. */
struct hw_clock {
    uint32_t last;
    uint64_t high;   /* cycles of the wraps seen */
};
void hw_clock_hal(struct hw_clock *c, struct hal_clock *hal);
uint32_t hw_cycles(void);

/* TIM6 update interrupt every period_us (1..65535 us). */
int hw_tick_timer_start(uint32_t period_us, uint8_t nvic_priority);

/*
 * FDCAN1 on PA11 (RX) / PA12 (TX), classic frames at BOARD_CAN_BITRATE. The acceptance
 * filters take exactly the node's identifiers: sensor_id into RX FIFO 0 (line 0: the
 * tick), the others into RX FIFO 1 (line 1); everything else is rejected in hardware.
 */
#define HW_CAN_FIFO_SENSOR 0u
#define HW_CAN_FIFO_OTHER 1u
#define HW_CAN_OTHER_IDS_MAX 4u
#define HW_NO_IRQ 0xFFu   /* nvic_priority: no interrupt, the caller polls */
struct hw_can {
    uint32_t tx_full;   /* frames refused: all three TX buffers pending */
};
int hw_can_init(struct hw_can *c, struct hal_can *hal, uint32_t sensor_id,
                const uint32_t *other_ids, uint32_t n_other, uint8_t nvic_priority);
/** Take one frame from a FIFO. @retval 0 @retval FH_ERR_TIMEOUT empty */
int hw_can_take(uint32_t fifo, struct fh_can_frame *f);
/** Acknowledge the new-message interrupt of a FIFO (before draining it). */
void hw_can_irq_ack(uint32_t fifo);

/*
 * hal_flash over the whole 512 KiB: offsets from BOARD_FLASH_BASE; erase whole pages,
 * write whole double words (aligned) into erased ones, read by memcpy (memory mapped).
 * The bootloader's own pages are refused (FH_ERR_RANGE).
 */
struct hw_flash {
    uint32_t errors;   /* operations the controller flagged */
};
void hw_flash_hal(struct hw_flash *f, struct hal_flash *hal);

/* The RNG (HSI48): 32 random bits; false if the RNG reports a seed or clock error. */
bool hw_rng_u32(uint32_t *out);

/* hal_reset: SYSRESETREQ. */
void hw_reset_hal(struct hal_reset *hal);
__attribute__((noreturn)) void hw_reset(void);

#endif
