/*
 * forcehil port/linux: libsodium behind boot_crypto_ops (SHA-256, Ed25519), plus the
 * SecurityAccess seed (randombytes) and key (SHA-256(secret + seed), first bytes).
 */
#ifndef FH_CRYPTO_SODIUM_H
#define FH_CRYPTO_SODIUM_H

#include <stddef.h>
#include <stdint.h>

#include "boot.h"

/** @retval 0 ready @retval FH_ERR_IO sodium_init() failed */
int crypto_sodium_init(struct boot_crypto *out);

void crypto_sodium_seed(uint8_t *seed, size_t len);
/** key = SHA-256(secret || seed)[0:key_len], key_len <= 32 */
void crypto_sodium_key(const uint8_t *secret, size_t secret_len, const uint8_t *seed,
                       size_t seed_len, uint8_t *key, size_t key_len);
/** SHA-256 of a buffer (for tests and tools). */
void crypto_sodium_sha256(const uint8_t *data, size_t len, uint8_t out[32]);

/* boot_crypto_ops' streaming SHA-256 (port/crypto_sodium_common.c, one at a time) */
void crypto_sodium_sha_begin(void *ctx);
void crypto_sodium_sha_update(void *ctx, const uint8_t *data, uint32_t len);
void crypto_sodium_sha_end(void *ctx, uint8_t out[BOOT_SHA256_LEN]);

#endif
