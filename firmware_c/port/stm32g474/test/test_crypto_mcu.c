/* port/stm32g474: the streaming Ed25519 verification of crypto_mcu.c gives the verdict of
 * libsodium's one-buffer crypto_sign_verify_detached on valid, altered and malformed
 * signatures; SHA-256 matches FIPS 180-4's "abc" example. */
#include <sodium.h>
#include <string.h>

#include "crypto_mcu.h"
#include "crypto_sodium.h"
#include "fh_test.h"
#include "flash_fake.h"

#define HEAD 64u
#define PAYLOAD 3000u
#define SECTOR 512u
#define FLASH (8u * SECTOR)

static uint8_t mem[FLASH];
static uint8_t msg[HEAD + PAYLOAD];
static struct flash_fake ff;
static struct hal_flash fl;

/* both verdicts for sig over msg (head in RAM, payload in the fake flash at offset 0) */
static void check_same(const uint8_t sig[64], const uint8_t pk[32], int expect_valid)
{
    flash_fake_init(&ff, &fl, mem, FLASH, SECTOR, 8u);
    CHECK_EQ_INT(hal_flash_write(&fl, 0u, msg + HEAD, (PAYLOAD + 7u) / 8u * 8u), 0);
    const int one_buffer = crypto_sign_verify_detached(sig, msg, sizeof msg, pk);
    const int streaming = crypto_mcu_ed25519_verify(sig, pk, msg, HEAD, &fl, 0u, PAYLOAD);
    CHECK_EQ_INT(streaming, one_buffer);
    CHECK_EQ_INT(streaming == 0, expect_valid);
}

int main(void)
{
    uint8_t pk[32], sk[64], pk2[32], sk2[64], seed[32], sig[64], bad[64];
    for (unsigned i = 0; i < sizeof seed; i++) {
        seed[i] = (uint8_t)(i * 11u + 3u);
    }
    crypto_sign_seed_keypair(pk, sk, seed);
    seed[0] ^= 1u;
    crypto_sign_seed_keypair(pk2, sk2, seed);
    for (unsigned i = 0; i < sizeof msg; i++) {
        msg[i] = (uint8_t)(i * 7u + 1u);
    }
    crypto_sign_detached(sig, NULL, msg, sizeof msg, sk);

    check_same(sig, pk, 1);
    check_same(sig, pk2, 0);                        /* another key */
    memcpy(bad, sig, 64);
    bad[10] ^= 0x20u;                               /* R altered */
    check_same(bad, pk, 0);
    memcpy(bad, sig, 64);
    bad[40] ^= 0x01u;                               /* S altered */
    check_same(bad, pk, 0);
    memcpy(bad, sig, 64);
    bad[63] |= 0xF0u;                               /* S not canonical (>= L) */
    check_same(bad, pk, 0);
    memset(bad, 0, 64);
    bad[0] = 1u;                                    /* R = identity: small order */
    check_same(bad, pk, 0);
    msg[HEAD + 1234u] ^= 0x80u;                     /* payload altered */
    check_same(sig, pk, 0);
    msg[HEAD + 1234u] ^= 0x80u;
    msg[5] ^= 0x01u;                                /* header altered */
    check_same(sig, pk, 0);
    msg[5] ^= 0x01u;
    check_same(sig, pk, 1);

    static const uint8_t abc_sha256[32] = {
        0xba, 0x78, 0x16, 0xbf, 0x8f, 0x01, 0xcf, 0xea, 0x41, 0x41, 0x40, 0xde, 0x5d, 0xae,
        0x22, 0x23, 0xb0, 0x03, 0x61, 0xa3, 0x96, 0x17, 0x7a, 0x9c, 0xb4, 0x10, 0xff, 0x61,
        0xf2, 0x00, 0x15, 0xad,
    };
    uint8_t h[32];
    crypto_sodium_sha256((const uint8_t *)"abc", 3u, h);
    CHECK(memcmp(h, abc_sha256, 32) == 0);
    return fh_test_done("test_crypto_mcu");
}
