/*
 * forcehil port: what the Linux and the STM32G474 ports' libsodium glue share (both
 * implement linux/crypto_sodium.h): streaming SHA-256 for boot_crypto_ops, the
 * SecurityAccess key derivation (SHA-256(secret || seed), the rule of the UDS client) and
 * a one-shot SHA-256. Each port adds crypto_sodium_init, the Ed25519 check and the seed.
 */
#include <string.h>

#include <sodium/crypto_hash_sha256.h>

#include "crypto_sodium.h"

static crypto_hash_sha256_state g_sha;

void crypto_sodium_sha_begin(void *ctx)
{
    (void)ctx;
    crypto_hash_sha256_init(&g_sha);
}

void crypto_sodium_sha_update(void *ctx, const uint8_t *data, uint32_t len)
{
    (void)ctx;
    crypto_hash_sha256_update(&g_sha, data, len);
}

void crypto_sodium_sha_end(void *ctx, uint8_t out[BOOT_SHA256_LEN])
{
    (void)ctx;
    crypto_hash_sha256_final(&g_sha, out);
}

void crypto_sodium_key(const uint8_t *secret, size_t secret_len, const uint8_t *seed,
                       size_t seed_len, uint8_t *key, size_t key_len)
{
    crypto_hash_sha256_state st;
    uint8_t h[crypto_hash_sha256_BYTES];
    crypto_hash_sha256_init(&st);
    crypto_hash_sha256_update(&st, secret, secret_len);
    crypto_hash_sha256_update(&st, seed, seed_len);
    crypto_hash_sha256_final(&st, h);
    memcpy(key, h, key_len < sizeof h ? key_len : sizeof h);
}

void crypto_sodium_sha256(const uint8_t *data, size_t len, uint8_t out[32])
{
    crypto_hash_sha256(out, data, len);
}
