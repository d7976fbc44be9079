#include "crypto_sodium.h"

#include <sodium.h>
#include <stdlib.h>
#include <string.h>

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
    .sha256_begin = crypto_sodium_sha_begin, .sha256_update = crypto_sodium_sha_update,
    .sha256_end = crypto_sodium_sha_end,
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
