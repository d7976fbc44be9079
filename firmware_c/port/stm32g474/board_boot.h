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

/* boot_uds_app hooks of both images: the seed from the RNG, a reset through the
 * bootloader; the key of an unprovisioned drive from the TEST secret only in a test build
 * (BOARD_UDS_TEST_KEY is then the compute_key hook, NULL in production) */
uint8_t board_uds_make_seed(void *ctx, uint8_t seed[UDS_SEED_LEN]);
#ifdef FORCEHIL_TEST_HOOKS
uint8_t board_uds_test_key(void *ctx, const uint8_t seed[UDS_SEED_LEN], uint8_t key[UDS_KEY_LEN]);
#define BOARD_UDS_TEST_KEY board_uds_test_key
#else
#define BOARD_UDS_TEST_KEY NULL
#endif
void board_uds_reset(void *ctx, uint8_t type);

#endif
