/*
 * port/stm32g474: the MCU image `make mcu` signs with `hil image build --board stm32g474`
 * goes through this board's boot code on the target CPU: downloaded into either slot of a
 * flash with the part's map and rules (4 KiB pages, 8-byte words), it verifies (SHA-256,
 * Ed25519 with libsodium, board id), boot_select runs it on trial, and the copy the
 * bootloader would jump to has its vector table where board.h says, with a reset vector
 * inside that copy. A byte changed in the payload condemns it.
 */
#include <stdio.h>
#include <string.h>

#include "board.h"
#include "board_boot.h"
#include "crypto_sodium.h"
#include "fh_test.h"
#include "flash_fake.h"

static uint8_t g_img[BOARD_SLOT_SIZE];
static uint32_t g_len;
static struct flash_fake ff;
static struct hal_flash fl;
static struct boot boot;

static void load(void)
{
    FILE *f = fopen(MCU_IMAGE_PATH, "rb");
    CHECK(f != NULL);
    if (f == NULL) {
        return;
    }
    g_len = (uint32_t)fread(g_img, 1, sizeof g_img, f);
    fclose(f);
    CHECK(g_len > IMAGE_HEADER_SIZE + BOARD_APP_PAD);
}

static void fresh_flash(void)
{
    static uint8_t mem[BOARD_FLASH_SIZE];
    flash_fake_init(&ff, &fl, mem, BOARD_FLASH_SIZE, BOARD_PAGE_SIZE, BOARD_WORD_SIZE);
    struct boot_config cfg;
    board_boot_config(&cfg);
    struct boot_crypto crypto;
    CHECK_EQ_INT(crypto_sodium_init(&crypto), 0);
    CHECK_EQ_INT(boot_init(&boot, &cfg, &fl, &crypto), 0);
}

static void download(int slot)
{
    const uint32_t off = boot.cfg.geo.slot_offset[slot];
    const uint32_t padded = (g_len + BOARD_WORD_SIZE - 1u) / BOARD_WORD_SIZE * BOARD_WORD_SIZE;
    CHECK_EQ_INT(hal_flash_write(&fl, off, g_img, padded), 0);
}

static void check_slot(int slot)
{
    fresh_flash();
    download(slot);
    struct image_header h;
    CHECK_EQ_INT(boot_verify_slot(&boot, slot, 0u, &h), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(h.board_id, FORCEHIL_BOARD_ID);
    CHECK_EQ_INT(boot_mark_bootable(&boot, slot, boot_next_gen(&boot)), 0);
    struct boot_decision d;
    CHECK_EQ_INT(boot_select(&boot, &d), 0);
    CHECK_EQ_INT(d.slot, slot);
    CHECK(d.trial);
    /* the copy linked for this slot, where the bootloader jumps (main_boot.c) */
    const uint32_t off = boot.cfg.geo.slot_offset[slot];
    const uint32_t vt = BOARD_APP_VECTORS(off, (uint32_t)slot);
    const uint32_t at = vt - BOARD_FLASH_BASE - off;   /* offset in the image */
    uint32_t sp, reset;
    memcpy(&sp, &g_img[at], 4);
    memcpy(&reset, &g_img[at + 4u], 4);
    CHECK(at + 8u <= g_len);
    CHECK(vt % 512u == 0u);
    CHECK(reset >= vt && reset < vt + BOARD_APP_MAX && (reset & 1u) == 1u);   /* Thumb */
    CHECK(sp > BOARD_RAM_BASE && sp <= BOARD_RAM_BASE + BOARD_RAM_SIZE);
}

int main(void)
{
    load();
    check_slot(0);
    check_slot(1);
    g_img[IMAGE_HEADER_SIZE + 1000u] ^= 1u;
    fresh_flash();
    download(1);
    struct image_header h;
    CHECK_EQ_INT(boot_verify_slot(&boot, 1, 0u, &h), IMAGE_VERDICT_BAD_HASH);
    return fh_test_done("test_image_mcu");
}
