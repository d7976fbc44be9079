#include "crypto_sodium.h"

#include <sodium.h>
#include <stdlib.h>
#include <string.h>

static crypto_hash_sha256_state g_sha;

static void sha_begin(void *ctx)
{
    (void)ctx;
    crypto_hash_sha256_init(&g_sha);
}

static void sha_update(void *ctx, const uint8_t *data, uint32_t len)
{
    (void)ctx;
    crypto_hash_sha256_update(&g_sha, data, len);
}

static void sha_end(void *ctx, uint8_t out[BOOT_SHA256_LEN])
{
    (void)ctx;
    crypto_hash_sha256_final(&g_sha, out);
}

/* Pure Ed25519 needs the whole message: on a part with memory-mapped flash it is a
 * pointer; here the slot is read into memory (the Linux port may allocate). */
static int ed_verify(void *ctx, const uint8_t sig[BOOT_SIG_LEN], const uint8_t pk[BOOT_PUBKEY_LEN],
                     const uint8_t *head, uint32_t head_len, const struct hal_flash *fl,
                     uint32_t offset, uint32_t len)
{
    (void)ctx;
    uint8_t *msg = malloc((size_t)head_len + len);
    if (msg == NULL) {
        return FH_ERR_IO;
    }
    memcpy(msg, head, head_len);
    int rc = hal_flash_read(fl, offset, msg + head_len, len);
    if (rc == FH_OK) {
        rc = crypto_sign_verify_detached(sig, msg, (unsigned long long)head_len + len, pk) == 0
                 ? 0 : -1;
    }
    free(msg);
    return rc;
}

static const struct boot_crypto_ops sodium_ops = {
    .sha256_begin = sha_begin, .sha256_update = sha_update, .sha256_end = sha_end,
    .ed25519_verify = ed_verify,
};

int crypto_sodium_init(struct boot_crypto *out)
{
    if (sodium_init() < 0) {
        return FH_ERR_IO;
    }
    out->ops = &sodium_ops;
    out->ctx = NULL;
    return FH_OK;
}

void crypto_sodium_seed(uint8_t *seed, size_t len)
{
    randombytes_buf(seed, len);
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
