/* boot/: header checks, verification verdicts, and a reset sweep: a power cut at every
 * flash operation of an update (erase, each word of each block, the BOOTABLE record,
 * the first boot's TRIAL record, CONFIRMED) must always come back to a running image. */
#include <sodium.h>
#include <stdlib.h>
#include <string.h>

#include "boot.h"
#include "boot_uds.h"
#include "crypto_sodium.h"
#include "fh_test.h"
#include "flash_fake.h"

#define SECTOR 512u
#define SLOT (24u * SECTOR)
#define FLASH_SIZE (2u * SECTOR + 2u * SLOT)
#define BOARD 0x46480001u
#define PAYLOAD_LEN 5000u

static uint8_t mem[FLASH_SIZE], snapshot[FLASH_SIZE];
static struct flash_fake ff;
static struct hal_flash fl;
static struct boot boot;
static uint8_t pk[32], sk[64], other_pk[32], other_sk[64];

static void put32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

/* An image: header (image.toml layout) + payload, signed with sk (NULL: unsigned). */
static uint32_t make_image(uint8_t *out, uint8_t major, uint32_t rollback, uint32_t board,
                           uint32_t len, const uint8_t *key)
{
    memset(out, 0, IMAGE_HEADER_SIZE);
    put32(&out[IMAGE_MAGIC_OFFSET], IMAGE_MAGIC);
    out[IMAGE_HEADER_VERSION_OFFSET] = IMAGE_HEADER_VERSION;
    out[IMAGE_HEADER_SIZE_OFFSET] = IMAGE_HEADER_SIZE;
    put32(&out[IMAGE_BOARD_ID_OFFSET], board);
    out[IMAGE_FW_MAJOR_OFFSET] = major;
    put32(&out[IMAGE_ROLLBACK_COUNTER_OFFSET], rollback);
    put32(&out[IMAGE_PAYLOAD_LEN_OFFSET], len);
    uint8_t *payload = out + IMAGE_HEADER_SIZE;
    for (uint32_t i = 0; i < len; i++) {
        payload[i] = (uint8_t)(i * 7u + major * 13u);
    }
    crypto_sodium_sha256(payload, len, &out[IMAGE_PAYLOAD_SHA256_OFFSET]);
    if (key != NULL) {
        uint8_t *msg = malloc(IMAGE_SIGNED_SIZE + len);
        memcpy(msg, out, IMAGE_SIGNED_SIZE);
        memcpy(msg + IMAGE_SIGNED_SIZE, payload, len);
        crypto_sign_detached(&out[IMAGE_SIGNATURE_OFFSET], NULL, msg, IMAGE_SIGNED_SIZE + len, key);
        free(msg);
    }
    return IMAGE_HEADER_SIZE + len;
}

static void setup(void)
{
    flash_fake_init(&ff, &fl, mem, FLASH_SIZE, SECTOR, 8u);
    struct boot_crypto crypto;
    CHECK_EQ_INT(crypto_sodium_init(&crypto), 0);
    struct boot_config cfg = {
        .geo = { .sector_size = SECTOR, .meta_offset = 0u,
                 .slot_offset = { 2u * SECTOR, 2u * SECTOR + SLOT }, .slot_size = SLOT },
        .board_id = BOARD,
    };
    memcpy(cfg.pubkey, pk, sizeof pk);
    CHECK_EQ_INT(boot_init(&boot, &cfg, &fl, &crypto), 0);
}

/* The programming path of boot_uds, as the UDS server drives it; stops at the first
 * failure (the power went). Returns 0 if the image was marked bootable. */
static int program(int running_slot, const uint8_t *img, uint32_t len)
{
    struct boot_uds u;
    boot_uds_init(&u, &boot, NULL, running_slot, false, 1, 0, 0);
    uint8_t out[16];
    uint16_t n = 0;
    uint8_t nrc = boot_uds_ops.routine_start(&u, UDS_RID_ERASE, img, IMAGE_HEADER_SIZE, out,
                                             sizeof out, &n);
    if (nrc != UDS_NRC_RESPONSE_PENDING) {
        return -1;
    }
    while ((nrc = boot_uds_ops.pending_poll(&u, out, sizeof out, &n)) == UDS_NRC_RESPONSE_PENDING) {
    }
    if (nrc != UDS_NRC_OK || boot_uds_ops.download_start(&u, 0, len) != UDS_NRC_OK) {
        return -1;
    }
    for (uint32_t off = 0; off < len; off += 1000u) {   /* 1000-byte blocks: staging */
        const uint16_t k = (uint16_t)(len - off < 1000u ? len - off : 1000u);
        if (boot_uds_ops.download_write(&u, off, img + off, k) != UDS_NRC_OK) {
            return -1;
        }
    }
    if (boot_uds_ops.download_exit(&u) != UDS_NRC_OK ||
        boot_uds_ops.routine_start(&u, UDS_RID_CHECK_MEMORY, NULL, 0, out, sizeof out, &n) !=
            UDS_NRC_RESPONSE_PENDING) {
        return -1;
    }
    while ((nrc = boot_uds_ops.pending_poll(&u, out, sizeof out, &n)) == UDS_NRC_RESPONSE_PENDING) {
    }
    if (nrc != UDS_NRC_OK || out[0] != IMAGE_VERDICT_OK) {
        return out[0] != IMAGE_VERDICT_OK ? 100 + out[0] : -1;
    }
    nrc = boot_uds_ops.routine_start(&u, UDS_RID_CHECK_DEPENDENCIES, NULL, 0, out, sizeof out, &n);
    return nrc == UDS_NRC_OK ? 0 : -1;
}

static uint8_t img1[IMAGE_HEADER_SIZE + PAYLOAD_LEN], img2[IMAGE_HEADER_SIZE + PAYLOAD_LEN];

static void test_verdicts(void)
{
    setup();
    uint8_t img[IMAGE_HEADER_SIZE + PAYLOAD_LEN];
    struct image_header h;
    uint32_t len = make_image(img, 2, 0, BOARD, PAYLOAD_LEN, sk);
    CHECK_EQ_INT(image_header_parse(img, &h), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(boot_check_header(&boot, &h, 0), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(boot_check_header(&boot, &h, 1), IMAGE_VERDICT_ROLLBACK);
    CHECK_EQ_INT(program(BOOT_SLOT_NONE, img, len), 0);
    CHECK_EQ_INT(boot_verify_slot(&boot, 0, 0, &h), IMAGE_VERDICT_OK);

    make_image(img, 2, 0, 0x1234u, PAYLOAD_LEN, sk);
    CHECK_EQ_INT(program(BOOT_SLOT_NONE, img, len), -1);   /* erase refused */
    CHECK_EQ_INT(image_header_parse(img, &h), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(boot_check_header(&boot, &h, 0), IMAGE_VERDICT_WRONG_BOARD);
    make_image(img, 2, 0, BOARD, PAYLOAD_LEN, NULL);
    CHECK_EQ_INT(image_header_parse(img, &h), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(boot_check_header(&boot, &h, 0), IMAGE_VERDICT_UNSIGNED);
    make_image(img, 2, 0, BOARD, PAYLOAD_LEN, sk);
    put32(&img[IMAGE_PAYLOAD_LEN_OFFSET], SLOT);
    CHECK_EQ_INT(image_header_parse(img, &h), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(boot_check_header(&boot, &h, 0), IMAGE_VERDICT_TOO_LARGE);
    img[0] ^= 1u;
    CHECK_EQ_INT(image_header_parse(img, &h), IMAGE_VERDICT_BAD_MAGIC);

    /* Erasing with a wrong board touched nothing. */
    CHECK_EQ_INT(boot_verify_slot(&boot, 0, 0, NULL), IMAGE_VERDICT_OK);

    /* Modified after signing, and signed with another key: found after the download. */
    len = make_image(img, 3, 0, BOARD, PAYLOAD_LEN, sk);
    img[IMAGE_HEADER_SIZE + 100] ^= 0x40u;
    CHECK_EQ_INT(program(0, img, len), 100 + IMAGE_VERDICT_BAD_HASH);
    len = make_image(img, 3, 0, BOARD, PAYLOAD_LEN, other_sk);
    CHECK_EQ_INT(program(0, img, len), 100 + IMAGE_VERDICT_BAD_SIGNATURE);
    struct boot_slot_state st;
    CHECK_EQ_INT(boot_slot_state(&boot, 1, &st), 0);
    CHECK(!st.bootable);
}

static void test_attempts_and_rollback_log(void)
{
    setup();
    CHECK_EQ_INT(boot_attempts_load(&boot), 0);
    CHECK_EQ_INT(boot_attempts_store(&boot, 2), 0);
    CHECK_EQ_INT(boot_attempts_load(&boot), 2);
    CHECK_EQ_INT(boot_attempts_store(&boot, 3), 0);
    CHECK_EQ_INT(boot_attempts_load(&boot), 3);
    CHECK_EQ_INT(boot_attempts_store(&boot, 0), 0);
    CHECK_EQ_INT(boot_attempts_load(&boot), 0);
    uint32_t r = 99;
    CHECK_EQ_INT(boot_rollback_min(&boot, &r), 0);
    CHECK_EQ_INT(r, 0);
    for (uint32_t v = 1; v < 200; v += 3) {   /* more than a sector's worth: compaction */
        CHECK_EQ_INT(boot_rollback_raise(&boot, v), 0);
    }
    CHECK_EQ_INT(boot_rollback_min(&boot, &r), 0);
    CHECK_EQ_INT(r, 199);
    CHECK_EQ_INT(boot_rollback_raise(&boot, 5), 0);   /* never lowered */
    CHECK_EQ_INT(boot_rollback_min(&boot, &r), 0);
    CHECK_EQ_INT(r, 199);
}

/* Boot like the Linux boot stage would, run the image; confirm only if `ok`. */
static int boot_once(bool confirm_ok, uint8_t *major)
{
    struct boot_decision d;
    (void)boot_select(&boot, &d);
    *major = d.slot == BOOT_SLOT_NONE ? 0u : d.hdr.fw_major;
    if (d.slot != BOOT_SLOT_NONE && d.trial && confirm_ok) {
        (void)boot_confirm(&boot, d.slot);
    }
    return d.slot;
}

static void test_reset_sweep(void)
{
    setup();
    const uint32_t len1 = make_image(img1, 1, 1, BOARD, PAYLOAD_LEN, sk);
    const uint32_t len2 = make_image(img2, 2, 2, BOARD, PAYLOAD_LEN, sk);
    CHECK_EQ_INT(program(BOOT_SLOT_NONE, img1, len1), 0);
    uint8_t major = 0;
    CHECK_EQ_INT(boot_once(true, &major), 0);
    CHECK_EQ_INT(major, 1);
    memcpy(snapshot, mem, sizeof mem);

    /* Count the operations of an undisturbed update + first boot + confirm. */
    const uint32_t ops0 = ff.n_erases + ff.n_writes;
    CHECK_EQ_INT(program(0, img2, len2), 0);
    CHECK_EQ_INT(boot_once(true, &major), 1);
    CHECK_EQ_INT(major, 2);
    const long total = (long)(ff.n_erases + ff.n_writes - ops0);
    CHECK(total > 600);   /* 24 sector erases + ~640 word writes + 3 records */

    int old_seen = 0, new_seen = 0;
    for (long k = 0; k <= total; k++) {
        memcpy(mem, snapshot, sizeof mem);
        flash_fake_cut_after(&ff, k);
        if (program(0, img2, len2) == 0) {
            (void)boot_once(true, &major);   /* the cut may also hit the first boot */
        }
        flash_fake_power_on(&ff);
        /* After the reset: a running image, and it verifies. */
        const int slot = boot_once(true, &major);
        CHECK(slot != BOOT_SLOT_NONE);
        CHECK(major == 1 || major == 2);
        if (slot != BOOT_SLOT_NONE) {
            CHECK_EQ_INT(boot_verify_slot(&boot, slot, 0, NULL), IMAGE_VERDICT_OK);
        }
        old_seen += major == 1;
        new_seen += major == 2;
        /* And a second reset settles on the same image. */
        uint8_t again = 0;
        CHECK_EQ_INT(boot_once(true, &again), slot);
        CHECK_EQ_INT(again, major);
    }
    CHECK(old_seen > 0 && new_seen > 0);
    printf("  reset sweep: %ld cut points, %d back on v1, %d on v2\n", total + 1, old_seen,
           new_seen);

    /* A new image that dies before confirming: the next reset returns to the old one. */
    memcpy(mem, snapshot, sizeof mem);
    CHECK_EQ_INT(program(0, img2, len2), 0);
    CHECK_EQ_INT(boot_once(false, &major), 1);   /* trial of v2, no confirm */
    CHECK_EQ_INT(major, 2);
    CHECK_EQ_INT(boot_once(true, &major), 0);
    CHECK_EQ_INT(major, 1);

    /* Anti-rollback: once v2 (counter 2) confirmed, v1 (counter 1) is never booted. */
    memcpy(mem, snapshot, sizeof mem);
    CHECK_EQ_INT(program(0, img2, len2), 0);
    CHECK_EQ_INT(boot_once(true, &major), 1);
    struct image_header h;
    CHECK_EQ_INT(boot_verify_slot(&boot, 0, 2, &h), IMAGE_VERDICT_ROLLBACK);
    CHECK_EQ_INT(program(1, img1, len1), -1);   /* and cannot be downloaded again */
}

int main(void)
{
    if (sodium_init() < 0) {
        return 1;
    }
    crypto_sign_keypair(pk, sk);
    crypto_sign_keypair(other_pk, other_sk);
    test_verdicts();
    test_attempts_and_rollback_log();
    test_reset_sweep();
    return fh_test_done("test_boot");
}
