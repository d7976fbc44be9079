/*
 * libFuzzer: the image header parser and what the boot stage does with a header it
 * reads from flash: header checks, streaming verification, the boot decision. Input:
 * the header (zero-padded to IMAGE_HEADER_SIZE), then payload bytes and a slot trailer
 * written into slot 0 of a fake flash. The crypto is a stand-in (a byte sum for
 * SHA-256, "valid" when the first signature byte is 0x5A) so that inputs can reach
 * every verdict; the real primitives are libsodium's and are not under test here.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "boot.h"
#include "fh_err.h"
#include "flash_fake.h"

#define SECTOR 256u
#define SLOT (8u * SECTOR)
#define META (BOOT_META_SECTORS * SECTOR)
#define FLASH_SIZE (META + 2u * SLOT)
#define BOARD 0x46480001u

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static uint8_t sum_state[BOOT_SHA256_LEN];
static uint32_t sum_n;

static void sha_begin(void *ctx)
{
    (void)ctx;
    memset(sum_state, 0, sizeof sum_state);
    sum_n = 0;
}

static void sha_update(void *ctx, const uint8_t *d, uint32_t len)
{
    (void)ctx;
    for (uint32_t i = 0; i < len; i++, sum_n++) {
        sum_state[sum_n % BOOT_SHA256_LEN] = (uint8_t)(sum_state[sum_n % BOOT_SHA256_LEN] + d[i]);
    }
}

static void sha_end(void *ctx, uint8_t out[BOOT_SHA256_LEN])
{
    (void)ctx;
    memcpy(out, sum_state, BOOT_SHA256_LEN);
}

static int sig_verify(void *ctx, const uint8_t sig[BOOT_SIG_LEN], const uint8_t pk[BOOT_PUBKEY_LEN],
                      const uint8_t *head, uint32_t head_len, const struct hal_flash *fl,
                      uint32_t offset, uint32_t len)
{
    (void)ctx;
    (void)pk;
    uint8_t b = 0;
    if (head_len > 0u) {
        b = head[head_len - 1u];   /* touch the ends of what we were given */
    }
    if (len > 0u && hal_flash_read(fl, offset + len - 1u, &b, 1) != FH_OK) {
        return -1;
    }
    (void)b;
    return sig[0] == 0x5au ? 0 : -1;
}

static const struct boot_crypto_ops crypto_ops = {
    .sha256_begin = sha_begin, .sha256_update = sha_update, .sha256_end = sha_end,
    .ed25519_verify = sig_verify,
};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    uint8_t raw[IMAGE_HEADER_SIZE];
    memset(raw, 0, sizeof raw);
    const size_t hn = size < sizeof raw ? size : sizeof raw;
    memcpy(raw, data, hn);
    struct image_header h;
    memset(&h, 0, sizeof h);
    (void)image_header_parse(raw, &h);

    static uint8_t mem[FLASH_SIZE];
    static struct flash_fake ff;
    struct hal_flash fl;
    flash_fake_init(&ff, &fl, mem, FLASH_SIZE, SECTOR, 8u);
    /* slot 0: the input as it stands (header, payload, anything up to the trailer) */
    const size_t n = size < SLOT ? size : SLOT;
    memcpy(mem + META, data, n);
    static struct boot boot;
    const struct boot_crypto crypto = { .ops = &crypto_ops, .ctx = NULL };
    const struct boot_config cfg = {
        .geo = { .sector_size = SECTOR, .meta_offset = 0u,
                 .slot_offset = { META, META + SLOT }, .slot_size = SLOT },
        .board_id = BOARD, .n_keys = 1,   /* key id 0: the fake SHA-256 of a zero key */
    };
    if (boot_init(&boot, &cfg, &fl, &crypto) != FH_OK) {
        __builtin_trap();
    }
    (void)boot_check_header(&boot, &h, 0u);
    struct image_header out;
    (void)boot_verify_slot(&boot, 0, 0u, &out);
    if (size >= KEY_UPDATE_SIZE) {   /* the same bytes as a key update (fake signature rule) */
        (void)boot_key_update(&boot, data);
        struct boot_revocation rev;
        (void)boot_revocation_load(&boot, &rev);
    }
    struct boot_decision dec;
    (void)boot_select(&boot, &dec);
    return 0;
}
