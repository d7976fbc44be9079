/* forcehil port/stm32g474: the boot context of this board (flash map of board.h, the
 * trusted key and board id of the build), for the bootloader and the application. */
#ifndef FH_STM32G474_BOARD_BOOT_H
#define FH_STM32G474_BOARD_BOOT_H

#include "boot.h"
#include "crypto_mcu.h"
#include "hw.h"
#include "uds_server.h"

/** The flash map of board.h, this build's board id and trusted key. */
void board_boot_config(struct boot_config *cfg);

/** @retval 0 @retval other boot_init's error */
int board_boot_init(struct boot *b, struct hw_flash *hf, struct hal_flash *fl);

/** SecurityAccess key: SHA-256(secret || seed), first UDS_KEY_LEN bytes (as the Linux port). */
void board_compute_key(const uint8_t seed[UDS_SEED_LEN], uint8_t key[UDS_KEY_LEN]);

#endif
