/* forcehil port/stm32g474: the boot configuration both images share (flash map, key). */
#include "board_boot.h"

#include <string.h>

#include "board.h"
#include "crypto_sodium.h"
#include "startup.h"

#if !defined(FORCEHIL_PUBKEYS) || !defined(FORCEHIL_N_PUBKEYS)
#error "FORCEHIL_PUBKEYS and FORCEHIL_N_PUBKEYS (cmake/trusted_keys.cmake) must be set by the build"
#endif
#ifndef FORCEHIL_BOARD_ID
#error "FORCEHIL_BOARD_ID must be set by the build"
#endif
#if defined(FORCEHIL_PRODUCTION) && (defined(FORCEHIL_TEST_HOOKS) || defined(FORCEHIL_SECURITY_SECRET))
#error "a production build has no test hooks and no compiled-in secret"
#endif

static const uint8_t g_pubkeys[FORCEHIL_N_PUBKEYS][BOOT_PUBKEY_LEN] = { FORCEHIL_PUBKEYS };

void board_boot_config(struct boot_config *cfg)
{
    const struct boot_config c = {
        .geo = { .sector_size = BOARD_PAGE_SIZE, .meta_offset = BOARD_META_OFFSET,
                 .slot_offset = { BOARD_SLOT_A_OFFSET, BOARD_SLOT_B_OFFSET },
                 .slot_size = BOARD_SLOT_SIZE },
        .board_id = FORCEHIL_BOARD_ID, .n_keys = FORCEHIL_N_PUBKEYS,
    };
    *cfg = c;
    memcpy(cfg->pubkeys, g_pubkeys, sizeof g_pubkeys);
}

#ifndef BOARD_CONFIG_ONLY
int board_boot_init(struct boot *b, struct hw_flash *hf, struct hal_flash *fl)
{
    hw_flash_hal(hf, fl);
    struct boot_crypto crypto;
    int rc = crypto_sodium_init(&crypto);
    if (rc != FH_OK) {
        return rc;
    }
    struct boot_config cfg;
    board_boot_config(&cfg);
    return boot_init(b, &cfg, fl, &crypto);
}

void crypto_mcu_random(uint8_t *out, size_t len)
{
    for (size_t i = 0; i < len; i += 4u) {
        uint32_t r = 0u;
        while (!hw_rng_u32(&r)) {
            /* a seed or clock error: the RNG recovers after a restart of the RNG
             * (RM0440 section 26.3.7); retry rather than hand out a weak seed */
        }
        const size_t n = len - i < 4u ? len - i : 4u;
        memcpy(out + i, &r, n);
    }
}

uint8_t board_uds_make_seed(void *ctx, uint8_t seed[UDS_SEED_LEN])
{
    (void)ctx;
    crypto_mcu_random(seed, UDS_SEED_LEN);
    return UDS_NRC_OK;
}

#ifdef FORCEHIL_TEST_HOOKS
uint8_t board_uds_test_key(void *ctx, const uint8_t seed[UDS_SEED_LEN], uint8_t key[UDS_KEY_LEN])
{
    (void)ctx;
    static const char secret[] = FORCEHIL_SECURITY_SECRET;
    crypto_sodium_key((const uint8_t *)secret, sizeof secret - 1u, seed, UDS_SEED_LEN, key,
                      UDS_KEY_LEN);
    return UDS_NRC_OK;
}
#endif
void board_uds_reset(void *ctx, uint8_t type)
{
    (void)ctx;
    (void)type;   /* hard and soft reset both go through the bootloader */
    hw_reset();
}

/* the start-up hooks of both images: nothing before main; a return or a fault resets
 * (an image on trial that faults is never chosen again) */
void startup_early_init(void)
{
}

void startup_exit(int rc)
{
    (void)rc;
    hw_reset();
}

void startup_fault(void)
{
    hw_reset();
}
#endif
