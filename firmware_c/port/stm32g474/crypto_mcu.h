/* forcehil port/stm32g474: what crypto_mcu.c adds to port/linux/crypto_sodium.h. */
#ifndef FH_CRYPTO_MCU_H
#define FH_CRYPTO_MCU_H

#include <stddef.h>
#include <stdint.h>

#include "boot.h"

/** Ed25519 over head[0:head_len] || flash[offset : offset + len], streaming. 0 if valid. */
int crypto_mcu_ed25519_verify(const uint8_t sig[BOOT_SIG_LEN], const uint8_t pk[BOOT_PUBKEY_LEN],
                              const uint8_t *head, uint32_t head_len,
                              const struct hal_flash *fl, uint32_t offset, uint32_t len);

/** Random bytes for the SecurityAccess seed: the image's hardware RNG (defined per image). */
void crypto_mcu_random(uint8_t *out, size_t len);

#endif
