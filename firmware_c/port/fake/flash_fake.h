/*
 * forcehil port/fake: in-memory flash with real-part rules, for unit tests: sector
 * erase (aligned), word writes (aligned, whole words), a word can only be written
 * while erased (all 0xFF). A power cut can be scheduled after N operations: that
 * operation is torn (half a sector erased; half a word programmed) and every later
 * one fails with FH_ERR_IO until flash_fake_power_on().
 */
#ifndef FH_FLASH_FAKE_H
#define FH_FLASH_FAKE_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"

struct flash_fake {
    uint8_t *mem;
    uint32_t size, sector_size, word_size;
    long ops_left;            /* < 0: no power cut scheduled */
    bool powered;
    uint32_t n_erases, n_writes;   /* sector erases, word writes */
};

/** mem is erased (0xFF) here. */
void flash_fake_init(struct flash_fake *f, struct hal_flash *hal, uint8_t *mem, uint32_t size,
                     uint32_t sector_size, uint32_t word_size);
/** Cut the power during the (n+1)-th erase/word write from now; n < 0 cancels. */
void flash_fake_cut_after(struct flash_fake *f, long n);
void flash_fake_power_on(struct flash_fake *f);

#endif
