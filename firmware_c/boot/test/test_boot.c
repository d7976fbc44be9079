/* boot/: header checks, verification verdicts, and a reset sweep: a power cut at every
 * flash operation of an update (erase, each word of each block, the BOOTABLE record,
 * the first boot's TRIAL record, CONFIRMED) must always come back to a running image. */
#include <sodium.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "boot.h"
#include "boot_uds.h"
#include "crypto_sodium.h"
#include "fh_test.h"
#include "flash_fake.h"

#define SECTOR 512u
#define SLOT (24u * SECTOR)
#define META (BOOT_META_SECTORS * SECTOR)
#define FLASH_SIZE (META + 2u * SLOT)
#define BOARD 0x46480001u
#define PAYLOAD_LEN 5000u

static uint8_t mem[FLASH_SIZE], snapshot[FLASH_SIZE];
static struct flash_fake ff;
static struct hal_flash fl;
static struct boot boot;
static uint8_t pk[32], sk[64], other_pk[32], other_sk[64], pk2[32], sk2[64];

static void put32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

/* Key id of a public key: SHA-256(pk)[0:4], little-endian (image.toml). */
static uint32_t key_id(const uint8_t *pub)
{
    uint8_t h[32];
    crypto_sodium_sha256(pub, 32, h);
    return (uint32_t)h[0] | ((uint32_t)h[1] << 8) | ((uint32_t)h[2] << 16) | ((uint32_t)h[3] << 24);
}

static uint32_t make_image_id(uint8_t *out, uint8_t major, uint32_t rollback, uint32_t board,
                              uint32_t len, const uint8_t *key, uint32_t claimed_id);

/* An image: header (image.toml layout) + payload, signed with sk (NULL: unsigned) and
 * naming its key id (libsodium's sk holds the public key in its second half). */
static uint32_t make_image(uint8_t *out, uint8_t major, uint32_t rollback, uint32_t board,
                           uint32_t len, const uint8_t *key)
{
    return make_image_id(out, major, rollback, board, len, key, key != NULL ? key_id(key + 32) : 0u);
}

static uint32_t make_image_id(uint8_t *out, uint8_t major, uint32_t rollback, uint32_t board,
                              uint32_t len, const uint8_t *key, uint32_t claimed_id)
{
    memset(out, 0, IMAGE_HEADER_SIZE);
    put32(&out[IMAGE_MAGIC_OFFSET], IMAGE_MAGIC);
    out[IMAGE_HEADER_VERSION_OFFSET] = IMAGE_HEADER_VERSION;
    out[IMAGE_HEADER_SIZE_OFFSET] = IMAGE_HEADER_SIZE;
    put32(&out[IMAGE_BOARD_ID_OFFSET], board);
    out[IMAGE_FW_MAJOR_OFFSET] = major;
    put32(&out[IMAGE_ROLLBACK_COUNTER_OFFSET], rollback);
    put32(&out[IMAGE_PAYLOAD_LEN_OFFSET], len);
    put32(&out[IMAGE_KEY_ID_OFFSET], claimed_id);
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
                 .slot_offset = { META, META + SLOT }, .slot_size = SLOT },
        .board_id = BOARD, .n_keys = 2,
    };
    memcpy(cfg.pubkeys[0], pk, sizeof pk);
    memcpy(cfg.pubkeys[1], pk2, sizeof pk2);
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
    len = make_image_id(img, 3, 0, BOARD, PAYLOAD_LEN, other_sk, key_id(pk));   /* forged id */
    CHECK_EQ_INT(program(0, img, len), 100 + IMAGE_VERDICT_BAD_SIGNATURE);
    /* An untrusted key under its own id: refused by the header, before any erase. */
    make_image(img, 3, 0, BOARD, PAYLOAD_LEN, other_sk);
    CHECK_EQ_INT(image_header_parse(img, &h), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(boot_check_header(&boot, &h, 0), IMAGE_VERDICT_UNKNOWN_KEY);
    CHECK_EQ_INT(program(0, img, len), -1);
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


/* A key update (image.toml [key_update]) revoking ids[0..n), signed by sign_sk as signer. */
static void make_update(uint8_t *u, uint32_t seq, const uint32_t *ids, unsigned n,
                        const uint8_t *sign_sk, uint32_t signer, uint32_t board)
{
    memset(u, 0, KEY_UPDATE_SIZE);
    put32(&u[KEY_UPDATE_MAGIC_OFFSET], KEY_UPDATE_MAGIC);
    u[KEY_UPDATE_FORMAT_VERSION_OFFSET] = KEY_UPDATE_VERSION;
    u[KEY_UPDATE_N_REVOKED_OFFSET] = (uint8_t)n;
    put32(&u[KEY_UPDATE_BOARD_ID_OFFSET], board);
    put32(&u[KEY_UPDATE_SEQ_OFFSET], seq);
    put32(&u[KEY_UPDATE_SIGNER_KEY_ID_OFFSET], signer);
    for (unsigned i = 0; i < n; i++) {
        put32(&u[KEY_UPDATE_REVOKED_OFFSET + 4u * i], ids[i]);
    }
    crypto_sign_detached(&u[KEY_UPDATE_SIGNATURE_OFFSET], NULL, u, KEY_UPDATE_SIGNED_SIZE, sign_sk);
}

/* Attack table rows: an image signed by a revoked key; a replayed or forged key update. */
static void test_key_revocation(void)
{
    setup();
    const uint32_t id1 = key_id(pk), id2 = key_id(pk2), id_other = key_id(other_pk);
    CHECK(boot_key_index(&boot, id1) == 0 && boot_key_index(&boot, id2) == 1);
    CHECK(boot_key_index(&boot, id_other) == -1);
    uint8_t img[IMAGE_HEADER_SIZE + PAYLOAD_LEN], upd[KEY_UPDATE_SIZE];
    struct image_header h;
    uint32_t len = make_image(img, 2, 0, BOARD, PAYLOAD_LEN, sk2);   /* the second key */
    CHECK_EQ_INT(program(BOOT_SLOT_NONE, img, len), 0);
    CHECK_EQ_INT(boot_verify_slot(&boot, 0, 0, &h), IMAGE_VERDICT_OK);

    struct boot_revocation rev;
    CHECK_EQ_INT(boot_revocation_load(&boot, &rev), 0);
    CHECK(rev.seq == 0u && rev.n_revoked == 0u);
    /* refused updates: untrusted signer, forged signature, other board, revoking all */
    make_update(upd, 1, &id2, 1, other_sk, id_other, BOARD);
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_UNKNOWN_KEY);
    make_update(upd, 1, &id2, 1, other_sk, id1, BOARD);
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_BAD_SIGNATURE);
    make_update(upd, 1, &id2, 1, sk, id1, 0x1234u);
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_WRONG_BOARD);
    const uint32_t both[2] = { id1, id2 };
    make_update(upd, 1, both, 2, sk, id1, BOARD);
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_LAST_KEY);
    CHECK_EQ_INT(boot_revocation_load(&boot, &rev), 0);
    CHECK(rev.seq == 0u);

    /* revoke the second key, signed by the first */
    make_update(upd, 5, &id2, 1, sk, id1, BOARD);
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(boot_revocation_load(&boot, &rev), 0);
    CHECK(rev.seq == 5u && rev.n_revoked == 1u && rev.revoked[0] == id2);
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_STALE_UPDATE);   /* replayed */
    make_update(upd, 9, NULL, 0, sk, id1, BOARD);                            /* un-revoke */
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_STALE_UPDATE);
    make_update(upd, 9, &id2, 1, sk2, id2, BOARD);                           /* by the revoked */
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_REVOKED_KEY);

    /* the revoked key's image: refused in the header, by verification and at boot */
    CHECK_EQ_INT(image_header_parse(img, &h), IMAGE_VERDICT_OK);
    CHECK_EQ_INT(boot_check_header(&boot, &h, 0), IMAGE_VERDICT_REVOKED_KEY);
    CHECK_EQ_INT(boot_verify_slot(&boot, 0, 0, NULL), IMAGE_VERDICT_REVOKED_KEY);
    CHECK_EQ_INT(program(BOOT_SLOT_NONE, img, len), -1);
    uint8_t major = 9;
    CHECK_EQ_INT(boot_once(true, &major), BOOT_SLOT_NONE);
    len = make_image(img, 3, 0, BOARD, PAYLOAD_LEN, sk);   /* the first key still works */
    CHECK_EQ_INT(program(BOOT_SLOT_NONE, img, len), 0);

    /* many updates: the log moves between its two sectors and keeps the newest */
    for (uint32_t seq = 10; seq < 10u + 3u * (SECTOR / KEY_UPDATE_SIZE); seq++) {
        make_update(upd, seq, &id2, 1, sk, id1, BOARD);
        CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_OK);
        CHECK_EQ_INT(boot_revocation_load(&boot, &rev), 0);
        CHECK(rev.seq == seq && rev.n_revoked == 1u && rev.revoked[0] == id2);
    }

    /* a power cut at every flash operation of an update: the old list or the new one */
    const uint32_t old_seq = rev.seq;
    memcpy(snapshot, mem, sizeof mem);
    make_update(upd, old_seq + 1u, &id2, 1, sk, id1, BOARD);
    for (uint32_t cut = 0; cut < 40u; cut++) {
        memcpy(mem, snapshot, sizeof mem);
        flash_fake_cut_after(&ff, cut);
        (void)boot_key_update(&boot, upd);
        flash_fake_cut_after(&ff, -1);
        flash_fake_power_on(&ff);
        CHECK_EQ_INT(boot_revocation_load(&boot, &rev), 0);
        CHECK(rev.seq == old_seq || rev.seq == old_seq + 1u);
        CHECK(rev.n_revoked == 1u && rev.revoked[0] == id2);
    }
}

/* Provisioning: written once, a torn write reads as not provisioned and can be redone. */
static void test_provisioning(void)
{
    setup();
    uint8_t id[BOOT_DEVICE_ID_LEN], secret[BOOT_SECRET_LEN], got_id[BOOT_DEVICE_ID_LEN],
        got[BOOT_SECRET_LEN];
    for (unsigned i = 0; i < sizeof id; i++) id[i] = (uint8_t)(0x10u + i);
    for (unsigned i = 0; i < sizeof secret; i++) secret[i] = (uint8_t)(0xA0u ^ i);
    CHECK_EQ_INT(boot_provisioned(&boot, NULL, NULL), 0);
    memcpy(snapshot, mem, sizeof mem);
    for (uint32_t cut = 0; cut < 12u; cut++) {
        memcpy(mem, snapshot, sizeof mem);
        flash_fake_cut_after(&ff, cut);
        const int rc = boot_provision(&boot, id, secret);
        flash_fake_cut_after(&ff, -1);
        flash_fake_power_on(&ff);
        const int st = boot_provisioned(&boot, got_id, got);
        CHECK(rc != 0 || st == 1);
        if (st == 0) {
            CHECK_EQ_INT(boot_provision(&boot, id, secret), 0);   /* redone after the cut */
        }
        CHECK_EQ_INT(boot_provisioned(&boot, got_id, got), 1);
        CHECK(memcmp(got_id, id, sizeof id) == 0 && memcmp(got, secret, sizeof got) == 0);
    }
    secret[0] ^= 1u;
    CHECK_EQ_INT(boot_provision(&boot, id, secret), FH_ERR_STATE);   /* never replaced */
    CHECK_EQ_INT(boot_provisioned(&boot, NULL, got), 1);
    CHECK(got[0] == (uint8_t)(secret[0] ^ 1u));
}

static uint8_t seed_counter;
static uint8_t t_seed(void *c, uint8_t *s) { (void)c; memset(s, ++seed_counter, UDS_SEED_LEN); return 0; }
static uint8_t t_key(void *c, const uint8_t *s, uint8_t *k) { (void)c; memcpy(k, s, UDS_KEY_LEN); return 0; }

/* SecurityAccess fails closed: no hooks, no secret means refused, never a constant. */
static void test_security_hooks(void)
{
    setup();
    struct boot_uds u;
    uint8_t seed[UDS_SEED_LEN], key[UDS_KEY_LEN];
    boot_uds_init(&u, &boot, NULL, BOOT_SLOT_NONE, false, 1, 0, 0);   /* no hooks */
    CHECK_EQ_INT(boot_uds_ops.make_seed(&u, seed), UDS_NRC_CONDITIONS_NOT_CORRECT);
    CHECK_EQ_INT(boot_uds_ops.compute_key(&u, seed, key), UDS_NRC_CONDITIONS_NOT_CORRECT);
    boot_uds_init(&u, NULL, NULL, BOOT_SLOT_NONE, false, 1, 0, 0);     /* no flash either */
    CHECK_EQ_INT(boot_uds_ops.make_seed(&u, seed), UDS_NRC_CONDITIONS_NOT_CORRECT);
    /* a production drive: a random source, no test key, not provisioned */
    const struct boot_uds_app prod = { .make_seed = t_seed };
    boot_uds_init(&u, &boot, &prod, BOOT_SLOT_NONE, false, 1, 0, 0);
    CHECK_EQ_INT(boot_uds_ops.make_seed(&u, seed), UDS_NRC_CONDITIONS_NOT_CORRECT);
    CHECK_EQ_INT(boot_uds_ops.compute_key(&u, seed, key), UDS_NRC_CONDITIONS_NOT_CORRECT);
    /* a test build's drive before provisioning: the test key hook */
    const struct boot_uds_app test_app = { .make_seed = t_seed, .compute_key = t_key };
    boot_uds_init(&u, &boot, &test_app, BOOT_SLOT_NONE, false, 1, 0, 0);
    CHECK_EQ_INT(boot_uds_ops.make_seed(&u, seed), 0);
    CHECK_EQ_INT(boot_uds_ops.compute_key(&u, seed, key), 0);
    CHECK(memcmp(key, seed, UDS_KEY_LEN) == 0);
    /* provisioned over the DID: the secret decides, the test hook is no longer asked */
    uint8_t rec[BOOT_DEVICE_ID_LEN + BOOT_SECRET_LEN];
    for (unsigned i = 0; i < sizeof rec; i++) rec[i] = (uint8_t)(i * 29u + 3u);
    CHECK_EQ_INT(boot_uds_ops.write_did(&u, UDS_DID_PROVISION, rec, 10), UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT);
    CHECK_EQ_INT(boot_uds_ops.write_did(&u, UDS_DID_PROVISION, rec, sizeof rec), 0);
    CHECK_EQ_INT(boot_uds_ops.write_did(&u, UDS_DID_PROVISION, rec, sizeof rec), UDS_NRC_CONDITIONS_NOT_CORRECT);
    uint8_t out[64];
    uint16_t n = 0;
    CHECK_EQ_INT(boot_uds_ops.read_did(&u, UDS_DID_DEVICE_ID, out, sizeof out, &n), 0);
    CHECK(n == BOOT_DEVICE_ID_LEN && memcmp(out, rec, n) == 0);
    CHECK_EQ_INT(boot_uds_ops.read_did(&u, UDS_DID_PROVISION, out, sizeof out, &n), UDS_NRC_REQUEST_OUT_OF_RANGE);
    boot_uds_init(&u, &boot, &prod, BOOT_SLOT_NONE, false, 1, 0, 0);
    CHECK_EQ_INT(boot_uds_ops.make_seed(&u, seed), 0);
    CHECK_EQ_INT(boot_uds_ops.compute_key(&u, seed, key), 0);
    uint8_t msg[BOOT_SECRET_LEN + UDS_SEED_LEN], h[32];
    memcpy(msg, rec + BOOT_DEVICE_ID_LEN, BOOT_SECRET_LEN);
    memcpy(msg + BOOT_SECRET_LEN, seed, UDS_SEED_LEN);
    crypto_sodium_sha256(msg, sizeof msg, h);
    CHECK(memcmp(key, h, UDS_KEY_LEN) == 0);
}

/* protocols/vectors/security.txt: the bytes hil/image makes must be taken here. */
static int hexval(char c)
{
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
}

static uint32_t read_hex_line(const char *path, const char *name, uint8_t *out, uint32_t cap)
{
    static char text[16384];
    FILE *f = fopen(path, "r");
    CHECK(f != NULL);
    if (f == NULL) {
        return 0;
    }
    const size_t n = fread(text, 1, sizeof text - 1u, f);
    fclose(f);
    text[n] = '\0';
    const size_t nl = strlen(name);
    for (char *line = text; line != NULL && *line != '\0';) {
        char *next = strchr(line, '\n');
        if (strncmp(line, name, nl) == 0 && line[nl] == ' ') {
            uint32_t k = 0;
            for (const char *h = line + nl + 1; hexval(h[0]) >= 0 && hexval(h[1]) >= 0 && k < cap;
                 h += 2) {
                out[k++] = (uint8_t)(hexval(h[0]) << 4 | hexval(h[1]));
            }
            return k;
        }
        line = next != NULL ? next + 1 : NULL;
    }
    return 0;
}

static void test_shared_vectors(void)
{
    uint8_t saved[32], saved2[32];
    memcpy(saved, pk, 32);
    memcpy(saved2, pk2, 32);
    /* the public keys as the test build trusts them */
    FILE *f = NULL;
    const char *files[2] = { TEST_KEYS_DIR "/TEST_ONLY_ed25519.pub",
                             TEST_KEYS_DIR "/TEST_ONLY_second_ed25519.pub" };
    uint8_t *dst[2] = { pk, pk2 };
    for (int i = 0; i < 2; i++) {
        char buf[256] = "";
        f = fopen(files[i], "r");
        CHECK(f != NULL);
        while (f != NULL && fgets(buf, sizeof buf, f) != NULL && buf[0] == '#') {
        }
        if (f != NULL) {
            fclose(f);
        }
        for (int k = 0; k < 32; k++) {
            dst[i][k] = (uint8_t)(hexval(buf[2 * k]) << 4 | hexval(buf[2 * k + 1]));
        }
    }
    setup();
    static uint8_t img[4096];
    uint8_t upd[KEY_UPDATE_SIZE];
    CHECK_EQ_INT(read_hex_line(SECURITY_VECTORS_PATH, "key_update", upd, sizeof upd), KEY_UPDATE_SIZE);
    const uint32_t len = read_hex_line(SECURITY_VECTORS_PATH, "image", img, sizeof img);
    CHECK_EQ_INT(len, IMAGE_HEADER_SIZE + 1024u);
    struct image_header h;
    CHECK_EQ_INT(image_header_parse(img, &h), IMAGE_VERDICT_OK);
    CHECK(h.key_id == key_id(pk) && h.rollback_counter == 5u && h.fw_minor == 2u);
    CHECK_EQ_INT(program(BOOT_SLOT_NONE, img, len), 0);
    CHECK_EQ_INT(boot_key_update(&boot, upd), IMAGE_VERDICT_OK);
    struct boot_revocation rev;
    CHECK_EQ_INT(boot_revocation_load(&boot, &rev), 0);
    CHECK(rev.seq == 7u && rev.n_revoked == 1u && rev.revoked[0] == key_id(pk2));
    CHECK_EQ_INT(boot_verify_slot(&boot, 0, 0, NULL), IMAGE_VERDICT_OK);   /* its key is not revoked */
    memcpy(pk, saved, 32);
    memcpy(pk2, saved2, 32);
}

int main(void)
{
    if (sodium_init() < 0) {
        return 1;
    }
    crypto_sign_keypair(pk, sk);
    crypto_sign_keypair(other_pk, other_sk);
    crypto_sign_keypair(pk2, sk2);
    test_verdicts();
    test_attempts_and_rollback_log();
    test_reset_sweep();
    test_key_revocation();
    test_provisioning();
    test_security_hooks();
    test_shared_vectors();
    return fh_test_done("test_boot");
}
