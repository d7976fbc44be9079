#include "boot.h"

#include <string.h>

#define META_ATTEMPTS 0u   /* sector index in the metadata area */
#define META_ROLLBACK 1u
#define META_PROVISION 2u
#define META_KEYS_A 3u     /* key updates: appended to one sector; when it is full, the */
#define META_KEYS_B 4u     /* other is erased and takes the next, so the one in force is never erased */
#define HASH_CHUNK 256u

/* Trailer record words (offset in the trailer sector). */
#define REC_BOOTABLE 0u
#define REC_TRIAL 8u
#define REC_CONFIRMED 16u

static const uint8_t rec_trial[BOOT_RECORD_LEN] = { 'T', 'R', 'I', 'A', 'L', 0, 0, 0 };
static const uint8_t rec_confirmed[BOOT_RECORD_LEN] = { 'C', 'O', 'N', 'F', 'I', 'R', 'M', 'D' };

/* Provisioning record: "FHPV", 4 zero bytes, device id, secret, then a commit word written
 * last: a torn write has no commit word and reads as not provisioned. */
#define PROV_DEVICE_ID 8u
#define PROV_SECRET (PROV_DEVICE_ID + BOOT_DEVICE_ID_LEN)
#define PROV_COMMIT (PROV_SECRET + BOOT_SECRET_LEN)
#define PROV_LEN (PROV_COMMIT + BOOT_RECORD_LEN)
static const uint8_t prov_magic[4] = { 'F', 'H', 'P', 'V' };
static const uint8_t prov_commit[BOOT_RECORD_LEN] = { 'P', 'R', 'O', 'V', 'I', 'S', 'N', 'D' };

static uint32_t le32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

static uint16_t le16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static bool erased(const uint8_t *p, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        if (p[i] != 0xFFu) {
            return false;
        }
    }
    return true;
}

int boot_init(struct boot *b, const struct boot_config *cfg, const struct hal_flash *fl,
              const struct boot_crypto *crypto)
{
    if (b == NULL || cfg == NULL || fl == NULL || crypto == NULL || crypto->ops == NULL ||
        crypto->ops->sha256_begin == NULL || crypto->ops->sha256_update == NULL ||
        crypto->ops->sha256_end == NULL || crypto->ops->ed25519_verify == NULL) {
        return FH_ERR_INVAL;
    }
    const struct boot_geometry *g = &cfg->geo;
    if (g->sector_size < KEY_UPDATE_SIZE || g->slot_size % g->sector_size != 0u ||
        g->slot_size < 2u * g->sector_size || cfg->n_keys == 0u || cfg->n_keys > BOOT_MAX_KEYS) {
        return FH_ERR_INVAL;
    }
    const uint32_t meta_end = g->meta_offset + BOOT_META_SECTORS * g->sector_size;
    for (int i = 0; i < BOOT_SLOTS; i++) {
        if (meta_end > g->slot_offset[i] && g->meta_offset < g->slot_offset[i] + g->slot_size) {
            return FH_ERR_INVAL;   /* the metadata sectors overlap a slot */
        }
    }
    b->cfg = *cfg;
    b->flash = *fl;
    b->crypto = *crypto;
    for (unsigned k = 0; k < cfg->n_keys; k++) {
        uint8_t h[BOOT_SHA256_LEN];
        crypto->ops->sha256_begin(crypto->ctx);
        crypto->ops->sha256_update(crypto->ctx, cfg->pubkeys[k], BOOT_PUBKEY_LEN);
        crypto->ops->sha256_end(crypto->ctx, h);
        b->key_ids[k] = le32(h);   /* key id: SHA-256(public key)[0:4], image.toml */
    }
    return FH_OK;
}

int boot_key_index(const struct boot *b, uint32_t key_id)
{
    for (unsigned k = 0; k < b->cfg.n_keys; k++) {
        if (b->key_ids[k] == key_id) {
            return (int)k;
        }
    }
    return -1;
}

static bool is_revoked(const struct boot_revocation *r, uint32_t key_id)
{
    for (unsigned i = 0; i < r->n_revoked; i++) {
        if (r->revoked[i] == key_id) {
            return true;
        }
    }
    return false;
}

uint32_t boot_slot_capacity(const struct boot *b)
{
    return b->cfg.geo.slot_size - b->cfg.geo.sector_size;
}

uint32_t boot_slot_sectors(const struct boot *b)
{
    return b->cfg.geo.slot_size / b->cfg.geo.sector_size;
}

static uint32_t trailer(const struct boot *b, int slot)
{
    return b->cfg.geo.slot_offset[slot] + boot_slot_capacity(b);
}

enum image_verdict image_header_parse(const uint8_t raw[IMAGE_HEADER_SIZE],
                                      struct image_header *h)
{
    memcpy(h->raw, raw, IMAGE_HEADER_SIZE);
    h->magic = le32(&raw[IMAGE_MAGIC_OFFSET]);
    h->header_version = le16(&raw[IMAGE_HEADER_VERSION_OFFSET]);
    h->header_size = le16(&raw[IMAGE_HEADER_SIZE_OFFSET]);
    h->board_id = le32(&raw[IMAGE_BOARD_ID_OFFSET]);
    h->fw_major = raw[IMAGE_FW_MAJOR_OFFSET];
    h->fw_minor = raw[IMAGE_FW_MINOR_OFFSET];
    h->fw_patch = raw[IMAGE_FW_PATCH_OFFSET];
    h->flags = raw[IMAGE_FLAGS_OFFSET];
    h->rollback_counter = le32(&raw[IMAGE_ROLLBACK_COUNTER_OFFSET]);
    h->payload_len = le32(&raw[IMAGE_PAYLOAD_LEN_OFFSET]);
    memcpy(h->payload_sha256, &raw[IMAGE_PAYLOAD_SHA256_OFFSET], BOOT_SHA256_LEN);
    h->key_id = le32(&raw[IMAGE_KEY_ID_OFFSET]);
    memcpy(h->signature, &raw[IMAGE_SIGNATURE_OFFSET], BOOT_SIG_LEN);
    if (h->magic != IMAGE_MAGIC) {
        return IMAGE_VERDICT_BAD_MAGIC;
    }
    if (h->header_version != IMAGE_HEADER_VERSION || h->header_size != IMAGE_HEADER_SIZE) {
        return IMAGE_VERDICT_BAD_HEADER_VERSION;
    }
    return IMAGE_VERDICT_OK;
}

enum image_verdict boot_check_header(const struct boot *b, const struct image_header *h,
                                     uint32_t rollback_min)
{
    static const uint8_t zero_sig[BOOT_SIG_LEN];
    if (h->board_id != b->cfg.board_id) {
        return IMAGE_VERDICT_WRONG_BOARD;
    }
    if (h->payload_len == 0u || h->payload_len > boot_slot_capacity(b) - IMAGE_HEADER_SIZE) {
        return IMAGE_VERDICT_TOO_LARGE;
    }
    if (h->rollback_counter < rollback_min) {
        return IMAGE_VERDICT_ROLLBACK;
    }
    if (memcmp(h->signature, zero_sig, BOOT_SIG_LEN) == 0) {
        return IMAGE_VERDICT_UNSIGNED;
    }
    if (boot_key_index(b, h->key_id) < 0) {
        return IMAGE_VERDICT_UNKNOWN_KEY;
    }
    struct boot_revocation rev;
    if (boot_revocation_load(b, &rev) != FH_OK || is_revoked(&rev, h->key_id)) {
        return IMAGE_VERDICT_REVOKED_KEY;
    }
    return IMAGE_VERDICT_OK;
}

int boot_slot_state(const struct boot *b, int slot, struct boot_slot_state *st)
{
    if (b == NULL || st == NULL || slot < 0 || slot >= BOOT_SLOTS) {
        return FH_ERR_INVAL;
    }
    uint8_t rec[3 * BOOT_RECORD_LEN];
    memset(st, 0, sizeof *st);
    const int err = hal_flash_read(&b->flash, trailer(b, slot), rec, sizeof rec);
    if (err != FH_OK) {
        return err;
    }
    /* BOOTABLE = "BOOT", gen, ~gen: a torn write leaves extra 1 bits in gen and in ~gen,
     * which no longer complement each other, so it never reads as valid. */
    const uint16_t gen = le16(&rec[4]), inv = le16(&rec[6]);
    st->bootable = memcmp(rec, "BOOT", 4) == 0 && (uint16_t)(gen ^ inv) == 0xFFFFu;
    st->gen = st->bootable ? gen : 0u;
    st->trial = !erased(&rec[REC_TRIAL], BOOT_RECORD_LEN);
    st->confirmed = memcmp(&rec[REC_CONFIRMED], rec_confirmed, BOOT_RECORD_LEN) == 0;
    return FH_OK;
}

void boot_verify_begin(const struct boot *b, struct boot_verify *v, int slot,
                       uint32_t rollback_min)
{
    memset(v, 0, sizeof *v);
    v->slot = slot;
    v->done = true;
    uint8_t raw[IMAGE_HEADER_SIZE];
    if (slot < 0 || slot >= BOOT_SLOTS ||
        hal_flash_read(&b->flash, b->cfg.geo.slot_offset[slot], raw, sizeof raw) != FH_OK) {
        v->verdict = IMAGE_VERDICT_FLASH_ERROR;
        return;
    }
    v->verdict = image_header_parse(raw, &v->hdr);
    if (v->verdict == IMAGE_VERDICT_OK) {
        v->verdict = boot_check_header(b, &v->hdr, rollback_min);
    }
    if (v->verdict == IMAGE_VERDICT_OK) {
        v->done = false;
        b->crypto.ops->sha256_begin(b->crypto.ctx);
    }
}

bool boot_verify_step(const struct boot *b, struct boot_verify *v, uint32_t max_bytes)
{
    if (v->done) {
        return true;
    }
    const uint32_t base = b->cfg.geo.slot_offset[v->slot] + IMAGE_HEADER_SIZE;
    uint8_t buf[HASH_CHUNK];
    uint32_t budget = max_bytes;
    while (v->hashed < v->hdr.payload_len && budget > 0u) {
        uint32_t n = v->hdr.payload_len - v->hashed;
        n = n < HASH_CHUNK ? n : HASH_CHUNK;
        if (hal_flash_read(&b->flash, base + v->hashed, buf, n) != FH_OK) {
            v->verdict = IMAGE_VERDICT_FLASH_ERROR;
            v->done = true;
            return true;
        }
        b->crypto.ops->sha256_update(b->crypto.ctx, buf, n);
        v->hashed += n;
        budget = budget > n ? budget - n : 0u;
    }
    if (v->hashed < v->hdr.payload_len) {
        return false;
    }
    uint8_t sha[BOOT_SHA256_LEN];
    b->crypto.ops->sha256_end(b->crypto.ctx, sha);
    v->done = true;
    if (memcmp(sha, v->hdr.payload_sha256, BOOT_SHA256_LEN) != 0) {
        v->verdict = IMAGE_VERDICT_BAD_HASH;
    } else if (b->crypto.ops->ed25519_verify(b->crypto.ctx, v->hdr.signature,
                                             b->cfg.pubkeys[boot_key_index(b, v->hdr.key_id)],
                                             v->hdr.raw, IMAGE_SIGNED_SIZE, &b->flash, base,
                                             v->hdr.payload_len) != 0) {
        v->verdict = IMAGE_VERDICT_BAD_SIGNATURE;
    } else {
        v->verdict = IMAGE_VERDICT_OK;
    }
    return true;
}

enum image_verdict boot_verify_slot(const struct boot *b, int slot, uint32_t rollback_min,
                                    struct image_header *out)
{
    struct boot_verify v;
    boot_verify_begin(b, &v, slot, rollback_min);
    while (!boot_verify_step(b, &v, UINT32_MAX)) {
    }
    if (out != NULL) {
        *out = v.hdr;
    }
    return v.verdict;
}

int boot_mark_bootable(const struct boot *b, int slot, uint16_t gen)
{
    if (b == NULL || slot < 0 || slot >= BOOT_SLOTS) {
        return FH_ERR_INVAL;
    }
    const uint16_t inv = (uint16_t)~gen;
    const uint8_t rec[BOOT_RECORD_LEN] = { 'B', 'O', 'O', 'T', (uint8_t)gen, (uint8_t)(gen >> 8),
                                           (uint8_t)inv, (uint8_t)(inv >> 8) };
    return hal_flash_write(&b->flash, trailer(b, slot) + REC_BOOTABLE, rec, sizeof rec);
}

uint16_t boot_next_gen(const struct boot *b)
{
    uint16_t gen = 0;
    for (int i = 0; i < BOOT_SLOTS; i++) {
        struct boot_slot_state st;
        if (boot_slot_state(b, i, &st) == FH_OK && st.bootable && st.gen > gen) {
            gen = st.gen;
        }
    }
    return (uint16_t)(gen + 1u);
}

int boot_select(const struct boot *b, struct boot_decision *out)
{
    if (b == NULL || out == NULL) {
        return FH_ERR_INVAL;
    }
    memset(out, 0, sizeof *out);
    out->slot = BOOT_SLOT_NONE;
    uint32_t rmin = 0;
    (void)boot_rollback_min(b, &rmin);
    struct boot_slot_state st[BOOT_SLOTS];
    for (int i = 0; i < BOOT_SLOTS; i++) {
        if (boot_slot_state(b, i, &st[i]) != FH_OK) {
            st[i].bootable = false;
        }
    }
    /* Candidates, newest first: confirmed images, and at most one never-tried image
     * newer than every confirmed one. A tried, unconfirmed image is never chosen. */
    int order[BOOT_SLOTS] = { 0, 1 };
    if (st[1].bootable && (!st[0].bootable || st[1].gen > st[0].gen)) {
        order[0] = 1;
        order[1] = 0;
    }
    for (int k = 0; k < BOOT_SLOTS; k++) {
        const int i = order[k];
        if (!st[i].bootable || (st[i].trial && !st[i].confirmed)) {
            continue;
        }
        struct image_header h;
        if (boot_verify_slot(b, i, rmin, &h) != IMAGE_VERDICT_OK) {
            continue;
        }
        out->slot = i;
        out->hdr = h;
        if (!st[i].confirmed) {
            out->trial = true;
            const int err = hal_flash_write(&b->flash, trailer(b, i) + REC_TRIAL, rec_trial,
                                            sizeof rec_trial);
            if (err != FH_OK) {
                /* Could not record the trial: booting it would risk an endless
                 * unconfirmed loop; take the next candidate instead. */
                out->slot = BOOT_SLOT_NONE;
                out->trial = false;
                continue;
            }
        }
        return FH_OK;
    }
    return FH_OK;
}

int boot_confirm(const struct boot *b, int slot)
{
    if (b == NULL || slot < 0 || slot >= BOOT_SLOTS) {
        return FH_ERR_INVAL;
    }
    struct boot_slot_state st;
    int err = boot_slot_state(b, slot, &st);
    if (err != FH_OK) {
        return err;
    }
    if (!st.confirmed) {
        err = hal_flash_write(&b->flash, trailer(b, slot) + REC_CONFIRMED, rec_confirmed,
                              sizeof rec_confirmed);
        if (err != FH_OK) {
            return err;
        }
    }
    uint8_t raw[IMAGE_HEADER_SIZE];
    struct image_header h;
    err = hal_flash_read(&b->flash, b->cfg.geo.slot_offset[slot], raw, sizeof raw);
    if (err != FH_OK) {
        return err;
    }
    if (image_header_parse(raw, &h) != IMAGE_VERDICT_OK) {
        return FH_ERR_STATE;
    }
    return boot_rollback_raise(b, h.rollback_counter);
}

/* ---- metadata logs: append-only words in a sector, erased when reset or full ---- */

static uint32_t meta(const struct boot *b, uint32_t sector)
{
    return b->cfg.geo.meta_offset + sector * b->cfg.geo.sector_size;
}

int boot_rollback_min(const struct boot *b, uint32_t *out)
{
    if (b == NULL || out == NULL) {
        return FH_ERR_INVAL;
    }
    *out = 0;
    uint8_t rec[BOOT_RECORD_LEN];
    for (uint32_t off = 0; off < b->cfg.geo.sector_size; off += BOOT_RECORD_LEN) {
        const int err = hal_flash_read(&b->flash, meta(b, META_ROLLBACK) + off, rec, sizeof rec);
        if (err != FH_OK) {
            return err;
        }
        if (erased(rec, sizeof rec)) {
            break;
        }
        /* "RB" + value + ~value: a torn write is ignored, never read as a high value. */
        const uint16_t lo = le16(&rec[2]), hi = le16(&rec[4]);
        const uint16_t chk = le16(&rec[6]);
        if (rec[0] == 'R' && rec[1] == 'B' && (uint16_t)(lo ^ hi ^ chk) == 0xFFFFu) {
            const uint32_t v = (uint32_t)lo | ((uint32_t)hi << 16);
            if (v > *out) {
                *out = v;
            }
        }
    }
    return FH_OK;
}

int boot_rollback_raise(const struct boot *b, uint32_t value)
{
    uint32_t cur = 0;
    int err = boot_rollback_min(b, &cur);
    if (err != FH_OK || value <= cur) {
        return err;
    }
    const uint16_t lo = (uint16_t)value, hi = (uint16_t)(value >> 16);
    const uint16_t chk = (uint16_t)~(lo ^ hi);
    const uint8_t rec[BOOT_RECORD_LEN] = { 'R', 'B', (uint8_t)lo, (uint8_t)(lo >> 8), (uint8_t)hi,
                                           (uint8_t)(hi >> 8), (uint8_t)chk, (uint8_t)(chk >> 8) };
    uint8_t cell[BOOT_RECORD_LEN];
    for (uint32_t off = 0; off < b->cfg.geo.sector_size; off += BOOT_RECORD_LEN) {
        err = hal_flash_read(&b->flash, meta(b, META_ROLLBACK) + off, cell, sizeof cell);
        if (err != FH_OK) {
            return err;
        }
        if (erased(cell, sizeof cell)) {
            return hal_flash_write(&b->flash, meta(b, META_ROLLBACK) + off, rec, sizeof rec);
        }
    }
    /* Full (hundreds of updates): compact. A reset between the two steps loses the
     * counter; a part with OTP counters would not have this window. */
    err = hal_flash_erase(&b->flash, meta(b, META_ROLLBACK), b->cfg.geo.sector_size);
    return err != FH_OK ? err : hal_flash_write(&b->flash, meta(b, META_ROLLBACK), rec, sizeof rec);
}

uint8_t boot_attempts_load(const struct boot *b)
{
    uint8_t rec[BOOT_RECORD_LEN];
    uint8_t n = 0;
    for (uint32_t off = 0; off < b->cfg.geo.sector_size && n < 0xFFu; off += BOOT_RECORD_LEN) {
        if (hal_flash_read(&b->flash, meta(b, META_ATTEMPTS) + off, rec, sizeof rec) != FH_OK) {
            return UDS_MAX_ATTEMPTS;   /* unreadable: assume the worst */
        }
        if (erased(rec, sizeof rec)) {
            break;
        }
        n++;   /* any programmed word, torn or not, is one failed attempt */
    }
    return n;
}

int boot_attempts_store(const struct boot *b, uint8_t attempts)
{
    if (attempts == 0u) {
        return hal_flash_erase(&b->flash, meta(b, META_ATTEMPTS), b->cfg.geo.sector_size);
    }
    static const uint8_t rec[BOOT_RECORD_LEN] = { 0 };
    const uint32_t max_n = b->cfg.geo.sector_size / BOOT_RECORD_LEN;
    for (uint8_t n = boot_attempts_load(b); n < attempts && n < max_n; n++) {
        const int err = hal_flash_write(&b->flash, meta(b, META_ATTEMPTS) + n * BOOT_RECORD_LEN,
                                        rec, sizeof rec);
        if (err != FH_OK) {
            return err;
        }
    }
    return FH_OK;
}

int boot_erase_slot_sector(const struct boot *b, int slot, uint32_t sector)
{
    if (b == NULL || slot < 0 || slot >= BOOT_SLOTS || sector >= boot_slot_sectors(b)) {
        return FH_ERR_INVAL;
    }
    return hal_flash_erase(&b->flash, b->cfg.geo.slot_offset[slot] + sector * b->cfg.geo.sector_size,
                           b->cfg.geo.sector_size);
}

/* ---- provisioning: the device's identity and SecurityAccess secret, written once ---- */

int boot_provisioned(const struct boot *b, uint8_t device_id[BOOT_DEVICE_ID_LEN],
                     uint8_t secret[BOOT_SECRET_LEN])
{
    uint8_t rec[PROV_LEN];
    const int err = hal_flash_read(&b->flash, meta(b, META_PROVISION), rec, sizeof rec);
    if (err != FH_OK) {
        return err;
    }
    const bool ok = memcmp(rec, prov_magic, sizeof prov_magic) == 0 &&
                    memcmp(&rec[PROV_COMMIT], prov_commit, BOOT_RECORD_LEN) == 0;
    if (ok && device_id != NULL) {
        memcpy(device_id, &rec[PROV_DEVICE_ID], BOOT_DEVICE_ID_LEN);
    }
    if (ok && secret != NULL) {
        memcpy(secret, &rec[PROV_SECRET], BOOT_SECRET_LEN);
    }
    memset(rec, 0, sizeof rec);   /* no copy of the secret left on the stack */
    return ok ? 1 : 0;
}

int boot_provision(const struct boot *b, const uint8_t device_id[BOOT_DEVICE_ID_LEN],
                   const uint8_t secret[BOOT_SECRET_LEN])
{
    const int st = boot_provisioned(b, NULL, NULL);
    if (st < 0) {
        return st;
    }
    if (st == 1) {
        return FH_ERR_STATE;   /* once: a second write would let anyone replace the secret */
    }
    /* A torn earlier attempt left words programmed: nothing valid to lose, start over. */
    int err = hal_flash_erase(&b->flash, meta(b, META_PROVISION), b->cfg.geo.sector_size);
    if (err != FH_OK) {
        return err;
    }
    uint8_t rec[PROV_COMMIT];
    memset(rec, 0, sizeof rec);
    memcpy(rec, prov_magic, sizeof prov_magic);
    memcpy(&rec[PROV_DEVICE_ID], device_id, BOOT_DEVICE_ID_LEN);
    memcpy(&rec[PROV_SECRET], secret, BOOT_SECRET_LEN);
    err = hal_flash_write(&b->flash, meta(b, META_PROVISION), rec, sizeof rec);
    memset(rec, 0, sizeof rec);
    if (err == FH_OK) {
        err = hal_flash_write(&b->flash, meta(b, META_PROVISION) + PROV_COMMIT, prov_commit,
                              sizeof prov_commit);
    }
    return err;
}

/* ---- key updates: signed revocation lists, the one of the highest seq in force ---- */

struct key_update {
    uint32_t magic, board_id, seq, signer;
    uint16_t version, n_revoked;
    uint32_t revoked[KEY_UPDATE_MAX_REVOKED];
};

static void key_update_parse(const uint8_t *raw, struct key_update *u)
{
    u->magic = le32(&raw[KEY_UPDATE_MAGIC_OFFSET]);
    u->version = le16(&raw[KEY_UPDATE_FORMAT_VERSION_OFFSET]);
    u->n_revoked = le16(&raw[KEY_UPDATE_N_REVOKED_OFFSET]);
    u->board_id = le32(&raw[KEY_UPDATE_BOARD_ID_OFFSET]);
    u->seq = le32(&raw[KEY_UPDATE_SEQ_OFFSET]);
    u->signer = le32(&raw[KEY_UPDATE_SIGNER_KEY_ID_OFFSET]);
    for (unsigned i = 0; i < KEY_UPDATE_MAX_REVOKED; i++) {
        u->revoked[i] = le32(&raw[KEY_UPDATE_REVOKED_OFFSET + 4u * i]);
    }
}

/* Structure, board and signature (by a built-in key); not the revocation rules. */
static enum image_verdict key_update_check(const struct boot *b, const uint8_t *raw,
                                           struct key_update *u)
{
    key_update_parse(raw, u);
    if (u->magic != KEY_UPDATE_MAGIC) {
        return IMAGE_VERDICT_BAD_MAGIC;
    }
    if (u->version != KEY_UPDATE_VERSION || u->n_revoked > KEY_UPDATE_MAX_REVOKED) {
        return IMAGE_VERDICT_BAD_HEADER_VERSION;
    }
    if (u->board_id != b->cfg.board_id) {
        return IMAGE_VERDICT_WRONG_BOARD;
    }
    const int k = boot_key_index(b, u->signer);
    if (k < 0) {
        return IMAGE_VERDICT_UNKNOWN_KEY;
    }
    if (b->crypto.ops->ed25519_verify(b->crypto.ctx, &raw[KEY_UPDATE_SIGNATURE_OFFSET],
                                      b->cfg.pubkeys[k], raw, KEY_UPDATE_SIGNED_SIZE, &b->flash,
                                      0u, 0u) != 0) {
        return IMAGE_VERDICT_BAD_SIGNATURE;
    }
    return IMAGE_VERDICT_OK;
}

static uint32_t key_slots(const struct boot *b)
{
    return b->cfg.geo.sector_size / KEY_UPDATE_SIZE;
}

static uint32_t key_slot_offset(const struct boot *b, unsigned sector, uint32_t slot)
{
    return meta(b, sector == 0u ? META_KEYS_A : META_KEYS_B) + slot * KEY_UPDATE_SIZE;
}

/* The stored update in force: *where = sector * key_slots + slot, or -1 for none. */
static int key_current(const struct boot *b, struct boot_revocation *out, int32_t *where)
{
    memset(out, 0, sizeof *out);
    *where = -1;
    /* Candidates by falling seq; only the first whose signature holds costs a verification
     * (a torn record fails it and the next lower one is taken). */
    uint64_t bound = UINT64_MAX;
    for (;;) {
        uint8_t raw[KEY_UPDATE_SIZE];
        struct key_update u;
        int32_t best = -1;
        uint32_t best_seq = 0;
        for (unsigned sec = 0; sec < 2u; sec++) {
            for (uint32_t i = 0; i < key_slots(b); i++) {
                const int err = hal_flash_read(&b->flash, key_slot_offset(b, sec, i), raw, 16u);
                if (err != FH_OK) {
                    return err;
                }
                const uint32_t seq = le32(&raw[KEY_UPDATE_SEQ_OFFSET]);
                if (le32(&raw[KEY_UPDATE_MAGIC_OFFSET]) != KEY_UPDATE_MAGIC || seq >= bound ||
                    (best >= 0 && seq <= best_seq)) {
                    continue;
                }
                best = (int32_t)(sec * key_slots(b) + i);
                best_seq = seq;
            }
        }
        if (best < 0) {
            return FH_OK;
        }
        const uint32_t sec = (uint32_t)best / key_slots(b), slot = (uint32_t)best % key_slots(b);
        const int err = hal_flash_read(&b->flash, key_slot_offset(b, sec, slot), raw, sizeof raw);
        if (err != FH_OK) {
            return err;
        }
        if (key_update_check(b, raw, &u) == IMAGE_VERDICT_OK) {
            out->seq = u.seq;
            out->n_revoked = u.n_revoked;
            memcpy(out->revoked, u.revoked, sizeof out->revoked);
            *where = best;
            return FH_OK;
        }
        bound = best_seq;
    }
}

int boot_revocation_load(const struct boot *b, struct boot_revocation *out)
{
    int32_t where;
    return key_current(b, out, &where);
}

enum image_verdict boot_key_update(const struct boot *b, const uint8_t upd[KEY_UPDATE_SIZE])
{
    struct key_update u;
    enum image_verdict v = key_update_check(b, upd, &u);
    if (v != IMAGE_VERDICT_OK) {
        return v;
    }
    struct boot_revocation cur;
    int32_t where;
    if (key_current(b, &cur, &where) != FH_OK) {
        return IMAGE_VERDICT_FLASH_ERROR;
    }
    if (is_revoked(&cur, u.signer)) {
        return IMAGE_VERDICT_REVOKED_KEY;
    }
    struct boot_revocation next = { .seq = u.seq, .n_revoked = u.n_revoked };
    memcpy(next.revoked, u.revoked, sizeof next.revoked);
    if (u.seq <= cur.seq) {
        return IMAGE_VERDICT_STALE_UPDATE;   /* a replayed or older update */
    }
    for (unsigned i = 0; i < cur.n_revoked; i++) {
        if (!is_revoked(&next, cur.revoked[i])) {
            return IMAGE_VERDICT_STALE_UPDATE;   /* a revoked key stays revoked */
        }
    }
    unsigned trusted_left = 0;
    for (unsigned k = 0; k < b->cfg.n_keys; k++) {
        trusted_left += is_revoked(&next, b->key_ids[k]) ? 0u : 1u;
    }
    if (trusted_left == 0u) {
        return IMAGE_VERDICT_LAST_KEY;   /* no key left to sign the next image */
    }
    /* Append after the last used slot of the sector in force; when it is full, erase the
     * other sector and start it: the update in force is never erased. */
    const unsigned cur_sec = where < 0 ? 0u : (unsigned)((uint32_t)where / key_slots(b));
    uint32_t free_slot = key_slots(b);
    for (uint32_t i = 0; i < key_slots(b); i++) {
        uint8_t raw[KEY_UPDATE_SIZE];
        if (hal_flash_read(&b->flash, key_slot_offset(b, cur_sec, i), raw, sizeof raw) != FH_OK) {
            return IMAGE_VERDICT_FLASH_ERROR;
        }
        if (erased(raw, sizeof raw)) {
            free_slot = i;
            break;
        }
    }
    unsigned sec = cur_sec;
    if (free_slot == key_slots(b)) {
        sec = 1u - cur_sec;
        free_slot = 0u;
        if (hal_flash_erase(&b->flash, meta(b, sec == 0u ? META_KEYS_A : META_KEYS_B),
                            b->cfg.geo.sector_size) != FH_OK) {
            return IMAGE_VERDICT_FLASH_ERROR;
        }
    }
    if (hal_flash_write(&b->flash, key_slot_offset(b, sec, free_slot), upd, KEY_UPDATE_SIZE) !=
        FH_OK) {
        return IMAGE_VERDICT_FLASH_ERROR;
    }
    struct boot_revocation check;
    if (boot_revocation_load(b, &check) != FH_OK || check.seq != u.seq) {
        return IMAGE_VERDICT_FLASH_ERROR;
    }
    return IMAGE_VERDICT_OK;
}
