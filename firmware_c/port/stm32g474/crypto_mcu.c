/*
 * forcehil port/stm32g474: libsodium (built from its source distribution, see
 * fetch_libsodium.sh) behind boot_crypto_ops, the same interface and the same library
 * as the Linux port (port/linux/crypto_sodium.h).
 *
 * Ed25519 is verified streaming: the signed message is the header's first
 * IMAGE_SIGNED_SIZE bytes and then up to 128 KiB of payload in flash, too large for RAM
 * and not contiguous, while libsodium's crypto_sign_verify_detached wants one buffer.
 * ed_verify below is libsodium's own verification (crypto_sign/ed25519/ref10/open.c)
 * with the message hashed in pieces: the same checks in the same order on libsodium's
 * field and group functions; only the SHA-512 input is fed in chunks. The target tests
 * check it against crypto_sign_verify_detached on valid, altered and non-canonical input.
 */
#include <string.h>

#include "crypto_sodium.h"
#include "crypto_mcu.h"

#include "sodium/crypto_hash_sha256.h"
#include "sodium/crypto_hash_sha512.h"
#include "sodium/crypto_verify_32.h"
#include "sodium/private/ed25519_ref10.h"

#define VERIFY_CHUNK 256u

int crypto_mcu_ed25519_verify(const uint8_t sig[BOOT_SIG_LEN], const uint8_t pk[BOOT_PUBKEY_LEN],
                              const uint8_t *head, uint32_t head_len,
                              const struct hal_flash *fl, uint32_t offset, uint32_t len)
{
    crypto_hash_sha512_state hs;
    uint8_t h[64];
    uint8_t rcheck[32];
    uint8_t chunk[VERIFY_CHUNK];
    ge25519_p3 A;
    ge25519_p2 R;

    if (sc25519_is_canonical(sig + 32) == 0 || ge25519_has_small_order(sig) != 0 ||
        ge25519_is_canonical(pk) == 0 || ge25519_has_small_order(pk) != 0 ||
        ge25519_frombytes_negate_vartime(&A, pk) != 0) {
        return -1;
    }
    crypto_hash_sha512_init(&hs);
    crypto_hash_sha512_update(&hs, sig, 32);
    crypto_hash_sha512_update(&hs, pk, 32);
    crypto_hash_sha512_update(&hs, head, head_len);
    for (uint32_t done = 0; done < len;) {
        const uint32_t n = len - done < VERIFY_CHUNK ? len - done : VERIFY_CHUNK;
        const int rc = hal_flash_read(fl, offset + done, chunk, n);
        if (rc != FH_OK) {
            return rc;
        }
        crypto_hash_sha512_update(&hs, chunk, n);
        done += n;
    }
    crypto_hash_sha512_final(&hs, h);
    sc25519_reduce(h);
    ge25519_double_scalarmult_vartime(&R, h, &A, sig + 32);
    ge25519_tobytes(rcheck, &R);
    return crypto_verify_32(rcheck, sig) == 0 ? 0 : -1;
}

static int ed_verify(void *ctx, const uint8_t sig[BOOT_SIG_LEN], const uint8_t pk[BOOT_PUBKEY_LEN],
                     const uint8_t *head, uint32_t head_len, const struct hal_flash *fl,
                     uint32_t offset, uint32_t len)
{
    (void)ctx;
    return crypto_mcu_ed25519_verify(sig, pk, head, head_len, fl, offset, len);
}

static const struct boot_crypto_ops mcu_ops = {
    .sha256_begin = crypto_sodium_sha_begin, .sha256_update = crypto_sodium_sha_update,
    .sha256_end = crypto_sodium_sha_end,
    .ed25519_verify = ed_verify,
};

int crypto_sodium_init(struct boot_crypto *out)
{
    /* no sodium_init(): nothing used here needs its CPU probing or randombytes */
    out->ops = &mcu_ops;
    out->ctx = NULL;
    return FH_OK;
}

void crypto_sodium_seed(uint8_t *seed, size_t len)
{
    crypto_mcu_random(seed, len);
}
