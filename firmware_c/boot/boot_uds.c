#include "boot_uds.h"

#include <string.h>

static void put_be32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v >> 24);
    p[1] = (uint8_t)(v >> 16);
    p[2] = (uint8_t)(v >> 8);
    p[3] = (uint8_t)v;
}

void boot_uds_init(struct boot_uds *u, struct boot *boot, const struct boot_uds_app *app,
                   int running_slot, bool running_on_trial, uint8_t fw_major, uint8_t fw_minor,
                   uint8_t fw_patch)
{
    memset(u, 0, sizeof *u);
    u->boot = boot;
    if (app != NULL) {
        u->app = *app;
    }
    u->running_slot = running_slot;
    u->running_on_trial = running_on_trial;
    u->fw_major = fw_major;
    u->fw_minor = fw_minor;
    u->fw_patch = fw_patch;
    u->state = BOOT_PROG_IDLE;
    u->target = running_slot == 0 ? 1 : 0;   /* never the image that runs */
    u->last_verdict = IMAGE_VERDICT_NOT_CHECKED;
}

static uint8_t op_session_check(void *ctx, uint8_t session)
{
    struct boot_uds *u = ctx;
    if (session == UDS_SESSION_PROGRAMMING && (u->boot == NULL || u->running_on_trial)) {
        /* No flash, or the running image is not confirmed: the other slot is its
         * fallback and must not be erased. */
        return UDS_NRC_CONDITIONS_NOT_CORRECT;
    }
    return u->app.session_check != NULL ? u->app.session_check(u->app.ctx, session) : UDS_NRC_OK;
}

static void op_session_ended(void *ctx)
{
    struct boot_uds *u = ctx;
    /* A half-done download stays in the slot, but nothing marks it bootable. */
    if (u->state != BOOT_PROG_BOOTABLE) {
        u->state = BOOT_PROG_IDLE;
    }
}

static uint8_t op_read_did(void *ctx, uint16_t did, uint8_t *out, uint16_t cap, uint16_t *len)
{
    struct boot_uds *u = ctx;
    uint32_t v32 = 0;
    bool is32 = false;
    switch (did) {
    case UDS_DID_SW_VERSION: {
        char text[16];
        unsigned n = 0;
        const uint8_t parts[3] = { u->fw_major, u->fw_minor, u->fw_patch };
        for (int i = 0; i < 3; i++) {
            char digits[4];
            unsigned k = 0;
            uint8_t p = parts[i];
            do {
                digits[k++] = (char)('0' + p % 10u);
                p = (uint8_t)(p / 10u);
            } while (p != 0u);
            while (k > 0u) {
                text[n++] = digits[--k];
            }
            if (i < 2) {
                text[n++] = '.';
            }
        }
        if (cap < n) {
            return UDS_NRC_RESPONSE_TOO_LONG;
        }
        memcpy(out, text, n);
        *len = (uint16_t)n;
        return UDS_NRC_OK;
    }
    case UDS_DID_RUNNING_SLOT:
    case UDS_DID_LAST_VERDICT:
        if (cap < 1u) {
            return UDS_NRC_RESPONSE_TOO_LONG;
        }
        out[0] = did == UDS_DID_RUNNING_SLOT ? (uint8_t)(u->running_slot + 1) : u->last_verdict;
        *len = 1u;
        return UDS_NRC_OK;
    case UDS_DID_BOARD_ID:
        if (u->boot == NULL) {
            return UDS_NRC_REQUEST_OUT_OF_RANGE;
        }
        v32 = u->boot->cfg.board_id;
        is32 = true;
        break;
    case UDS_DID_SLOT_CAPACITY:
        if (u->boot == NULL) {
            return UDS_NRC_REQUEST_OUT_OF_RANGE;
        }
        v32 = boot_slot_capacity(u->boot);
        is32 = true;
        break;
    case UDS_DID_ROLLBACK_MIN:
        if (u->boot == NULL || boot_rollback_min(u->boot, &v32) != FH_OK) {
            return UDS_NRC_CONDITIONS_NOT_CORRECT;
        }
        is32 = true;
        break;
    case UDS_DID_DEVICE_ID:
        if (u->boot == NULL || boot_provisioned(u->boot, out, NULL) != 1) {
            return UDS_NRC_CONDITIONS_NOT_CORRECT;   /* not provisioned */
        }
        if (cap < BOOT_DEVICE_ID_LEN) {
            return UDS_NRC_RESPONSE_TOO_LONG;
        }
        *len = BOOT_DEVICE_ID_LEN;
        return UDS_NRC_OK;
    case UDS_DID_TRUSTED_KEYS:
        if (u->boot == NULL) {
            return UDS_NRC_REQUEST_OUT_OF_RANGE;
        }
        if (cap < 4u * u->boot->cfg.n_keys) {
            return UDS_NRC_RESPONSE_TOO_LONG;
        }
        for (unsigned k = 0; k < u->boot->cfg.n_keys; k++) {
            put_be32(&out[4u * k], u->boot->key_ids[k]);
        }
        *len = (uint16_t)(4u * u->boot->cfg.n_keys);
        return UDS_NRC_OK;
    case UDS_DID_REVOKED_KEYS: {
        struct boot_revocation rev;
        if (u->boot == NULL || boot_revocation_load(u->boot, &rev) != FH_OK) {
            return UDS_NRC_CONDITIONS_NOT_CORRECT;
        }
        if (cap < 4u + 4u * rev.n_revoked) {
            return UDS_NRC_RESPONSE_TOO_LONG;
        }
        put_be32(out, rev.seq);
        for (unsigned i = 0; i < rev.n_revoked; i++) {
            put_be32(&out[4u + 4u * i], rev.revoked[i]);
        }
        *len = (uint16_t)(4u + 4u * rev.n_revoked);
        return UDS_NRC_OK;
    }
    default:
        break;
    }
    if (is32) {
        if (cap < 4u) {
            return UDS_NRC_RESPONSE_TOO_LONG;
        }
        put_be32(out, v32);
        *len = 4u;
        return UDS_NRC_OK;
    }
    return u->app.read_did != NULL ? u->app.read_did(u->app.ctx, did, out, cap, len)
                                   : UDS_NRC_REQUEST_OUT_OF_RANGE;
}

static uint8_t op_write_did(void *ctx, uint16_t did, const uint8_t *data, uint16_t len)
{
    struct boot_uds *u = ctx;
    if (did == UDS_DID_PROVISION) {
        /* hil provision: device id + secret, once; never readable back */
        if (len != BOOT_DEVICE_ID_LEN + BOOT_SECRET_LEN) {
            return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
        }
        if (u->boot == NULL) {
            return UDS_NRC_CONDITIONS_NOT_CORRECT;   /* no flash to keep it in */
        }
        const int err = boot_provision(u->boot, data, data + BOOT_DEVICE_ID_LEN);
        return err == FH_OK          ? UDS_NRC_OK
               : err == FH_ERR_STATE ? UDS_NRC_CONDITIONS_NOT_CORRECT
                                     : UDS_NRC_GENERAL_PROGRAMMING_FAILURE;
    }
    return u->app.write_did != NULL ? u->app.write_did(u->app.ctx, did, data, len)
                                    : UDS_NRC_REQUEST_OUT_OF_RANGE;
}

static uint8_t op_make_seed(void *ctx, uint8_t seed[UDS_SEED_LEN])
{
    struct boot_uds *u = ctx;
    /* Fail closed: no random source, or no secret to check a key against, is a refusal. */
    if (u->app.make_seed == NULL || u->state == BOOT_PROG_VERIFYING) {
        return UDS_NRC_CONDITIONS_NOT_CORRECT;   /* (the key shares the SHA-256 of a check) */
    }
    const int prov = u->boot != NULL ? boot_provisioned(u->boot, NULL, NULL) : 0;
    if (prov < 0 || (prov == 0 && u->app.compute_key == NULL)) {
        return UDS_NRC_CONDITIONS_NOT_CORRECT;
    }
    return u->app.make_seed(u->app.ctx, seed);
}

static uint8_t op_compute_key(void *ctx, const uint8_t seed[UDS_SEED_LEN], uint8_t key[UDS_KEY_LEN])
{
    struct boot_uds *u = ctx;
    if (u->state == BOOT_PROG_VERIFYING) {
        return UDS_NRC_CONDITIONS_NOT_CORRECT;
    }
    uint8_t secret[BOOT_SECRET_LEN];
    const int prov = u->boot != NULL ? boot_provisioned(u->boot, NULL, secret) : 0;
    if (prov == 1) {
        /* key = SHA-256(secret || seed)[0:key_len], protocols/uds.toml */
        uint8_t h[BOOT_SHA256_LEN];
        const struct boot_crypto *c = &u->boot->crypto;
        c->ops->sha256_begin(c->ctx);
        c->ops->sha256_update(c->ctx, secret, BOOT_SECRET_LEN);
        c->ops->sha256_update(c->ctx, seed, UDS_SEED_LEN);
        c->ops->sha256_end(c->ctx, h);
        memcpy(key, h, UDS_KEY_LEN);
        memset(secret, 0, sizeof secret);
        memset(h, 0, sizeof h);
        return UDS_NRC_OK;
    }
    if (prov == 0 && u->app.compute_key != NULL) {
        return u->app.compute_key(u->app.ctx, seed, key);
    }
    return UDS_NRC_CONDITIONS_NOT_CORRECT;
}

static uint8_t op_load_attempts(void *ctx)
{
    struct boot_uds *u = ctx;
    return u->boot != NULL ? boot_attempts_load(u->boot) : 0u;
}

static void op_store_attempts(void *ctx, uint8_t attempts)
{
    struct boot_uds *u = ctx;
    if (u->boot != NULL) {
        (void)boot_attempts_store(u->boot, attempts);
    }
}

static uint8_t erase_start(struct boot_uds *u, const uint8_t *opt, uint16_t opt_len)
{
    if (opt_len != IMAGE_HEADER_SIZE) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    if (u->state == BOOT_PROG_DOWNLOADING) {
        return UDS_NRC_CONDITIONS_NOT_CORRECT;
    }
    uint32_t rmin = 0;
    if (boot_rollback_min(u->boot, &rmin) != FH_OK) {
        return UDS_NRC_GENERAL_PROGRAMMING_FAILURE;
    }
    /* Everything the header alone tells is checked before a single sector is erased. */
    enum image_verdict v = image_header_parse(opt, &u->hdr);
    if (v == IMAGE_VERDICT_OK) {
        v = boot_check_header(u->boot, &u->hdr, rmin);
    }
    u->last_verdict = (uint8_t)v;
    if (v != IMAGE_VERDICT_OK) {
        u->state = BOOT_PROG_IDLE;
        return UDS_NRC_REQUEST_OUT_OF_RANGE;
    }
    u->last_verdict = IMAGE_VERDICT_NOT_CHECKED;
    u->image_len = IMAGE_HEADER_SIZE + u->hdr.payload_len;
    u->erase_next = 0;
    u->state = BOOT_PROG_ERASING;
    u->pending_rid = UDS_RID_ERASE;
    return UDS_NRC_RESPONSE_PENDING;
}

static uint8_t op_routine_start(void *ctx, uint16_t rid, const uint8_t *opt, uint16_t opt_len,
                                uint8_t *out, uint16_t cap, uint16_t *len)
{
    struct boot_uds *u = ctx;
    if (u->boot == NULL || cap < 1u) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;
    }
    switch (rid) {
    case UDS_RID_ERASE:
        return erase_start(u, opt, opt_len);
    case UDS_RID_CHECK_MEMORY: {
        if (opt_len != 0u) {
            return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
        }
        if (u->state != BOOT_PROG_DOWNLOADED && u->state != BOOT_PROG_VERIFIED) {
            return UDS_NRC_REQUEST_SEQUENCE_ERROR;
        }
        uint32_t rmin = 0;
        (void)boot_rollback_min(u->boot, &rmin);
        boot_verify_begin(u->boot, &u->verify, u->target, rmin);
        u->state = BOOT_PROG_VERIFYING;
        u->pending_rid = UDS_RID_CHECK_MEMORY;
        return UDS_NRC_RESPONSE_PENDING;
    }
    case UDS_RID_UPDATE_KEYS: {
        if (opt_len != KEY_UPDATE_SIZE) {
            return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
        }
        if (u->state == BOOT_PROG_VERIFYING) {
            return UDS_NRC_CONDITIONS_NOT_CORRECT;
        }
        u->last_verdict = (uint8_t)boot_key_update(u->boot, opt);
        out[0] = u->last_verdict;   /* the routine ran: its verdict is the status record */
        *len = 1u;
        return UDS_NRC_OK;
    }
    case UDS_RID_CHECK_DEPENDENCIES: {
        if (opt_len != 0u) {
            return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
        }
        if (u->state != BOOT_PROG_VERIFIED) {
            return UDS_NRC_REQUEST_SEQUENCE_ERROR;
        }
        if (boot_mark_bootable(u->boot, u->target, boot_next_gen(u->boot)) != FH_OK) {
            return UDS_NRC_GENERAL_PROGRAMMING_FAILURE;
        }
        u->state = BOOT_PROG_BOOTABLE;
        out[0] = IMAGE_VERDICT_OK;
        *len = 1u;
        return UDS_NRC_OK;
    }
    default:
        return UDS_NRC_REQUEST_OUT_OF_RANGE;
    }
}

static uint8_t op_routine_results(void *ctx, uint16_t rid, uint8_t *out, uint16_t cap,
                                  uint16_t *len)
{
    struct boot_uds *u = ctx;
    if (rid != UDS_RID_ERASE && rid != UDS_RID_CHECK_MEMORY && rid != UDS_RID_CHECK_DEPENDENCIES &&
        rid != UDS_RID_UPDATE_KEYS) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;
    }
    if (cap < 1u) {
        return UDS_NRC_RESPONSE_TOO_LONG;
    }
    out[0] = u->last_verdict;
    *len = 1u;
    return UDS_NRC_OK;
}

static uint8_t op_pending_poll(void *ctx, uint8_t *out, uint16_t cap, uint16_t *len)
{
    struct boot_uds *u = ctx;
    if (cap < 1u) {
        return UDS_NRC_GENERAL_REJECT;
    }
    if (u->state == BOOT_PROG_ERASING) {
        const uint32_t n = boot_slot_sectors(u->boot);
        for (uint32_t k = 0; k < BOOT_UDS_ERASE_SECTORS_PER_POLL && u->erase_next < n; k++) {
            /* Trailer first: from the first erased sector on, the slot is not bootable. */
            const uint32_t sector = u->erase_next == 0u ? n - 1u : u->erase_next - 1u;
            if (boot_erase_slot_sector(u->boot, u->target, sector) != FH_OK) {
                u->state = BOOT_PROG_IDLE;
                return UDS_NRC_GENERAL_PROGRAMMING_FAILURE;
            }
            u->erase_next++;
        }
        if (u->erase_next < n) {
            return UDS_NRC_RESPONSE_PENDING;
        }
        u->state = BOOT_PROG_ERASED;
        out[0] = IMAGE_VERDICT_OK;
        *len = 1u;
        return UDS_NRC_OK;
    }
    if (u->state == BOOT_PROG_VERIFYING) {
        if (!boot_verify_step(u->boot, &u->verify, BOOT_UDS_VERIFY_BYTES_PER_POLL)) {
            return UDS_NRC_RESPONSE_PENDING;
        }
        u->last_verdict = (uint8_t)u->verify.verdict;
        u->state = u->verify.verdict == IMAGE_VERDICT_OK ? BOOT_PROG_VERIFIED : BOOT_PROG_IDLE;
        out[0] = u->last_verdict;   /* the routine ran: its result is the status record */
        *len = 1u;
        return UDS_NRC_OK;
    }
    return UDS_NRC_GENERAL_REJECT;
}

static uint8_t op_download_start(void *ctx, uint32_t address, uint32_t size)
{
    struct boot_uds *u = ctx;
    if (u->boot == NULL) {
        return UDS_NRC_UPLOAD_DOWNLOAD_NOT_ACCEPTED;
    }
    if (u->state != BOOT_PROG_ERASED) {
        return UDS_NRC_CONDITIONS_NOT_CORRECT;   /* erase with the header first */
    }
    if (address != 0u || size != u->image_len) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;     /* slot-relative, exactly the image */
    }
    u->written = 0;
    u->stage_len = 0;
    u->state = BOOT_PROG_DOWNLOADING;
    return UDS_NRC_OK;
}

static int write_words(struct boot_uds *u, const uint8_t *data, uint32_t n)
{
    const int err = hal_flash_write(&u->boot->flash,
                                    u->boot->cfg.geo.slot_offset[u->target] + u->written, data, n);
    if (err == FH_OK) {
        u->written += n;
    }
    return err;
}

static uint8_t op_download_write(void *ctx, uint32_t offset, const uint8_t *data, uint16_t len)
{
    struct boot_uds *u = ctx;
    if (u->state != BOOT_PROG_DOWNLOADING || offset != u->written + u->stage_len) {
        return UDS_NRC_REQUEST_SEQUENCE_ERROR;
    }
    uint32_t i = 0;
    while (u->stage_len > 0u && u->stage_len < BOOT_RECORD_LEN && i < len) {
        u->stage[u->stage_len++] = data[i++];
        if (u->stage_len == BOOT_RECORD_LEN) {
            if (write_words(u, u->stage, BOOT_RECORD_LEN) != FH_OK) {
                return UDS_NRC_GENERAL_PROGRAMMING_FAILURE;
            }
            u->stage_len = 0;
        }
    }
    const uint32_t whole = ((len - i) / BOOT_RECORD_LEN) * BOOT_RECORD_LEN;
    if (whole > 0u && write_words(u, &data[i], whole) != FH_OK) {
        return UDS_NRC_GENERAL_PROGRAMMING_FAILURE;
    }
    i += whole;
    while (i < len && u->stage_len < BOOT_RECORD_LEN) {
        u->stage[u->stage_len++] = data[i++];
    }
    return UDS_NRC_OK;
}

static uint8_t op_download_exit(void *ctx)
{
    struct boot_uds *u = ctx;
    if (u->state != BOOT_PROG_DOWNLOADING) {
        return UDS_NRC_REQUEST_SEQUENCE_ERROR;
    }
    if (u->stage_len > 0u) {
        memset(&u->stage[u->stage_len], 0xFF, BOOT_RECORD_LEN - u->stage_len);
        if (write_words(u, u->stage, BOOT_RECORD_LEN) != FH_OK) {
            return UDS_NRC_GENERAL_PROGRAMMING_FAILURE;
        }
        u->stage_len = 0;
    }
    u->state = BOOT_PROG_DOWNLOADED;
    return UDS_NRC_OK;
}

static void op_reset(void *ctx, uint8_t type)
{
    struct boot_uds *u = ctx;
    if (u->app.reset != NULL) {
        u->app.reset(u->app.ctx, type);
    }
}

const struct uds_server_ops boot_uds_ops = {
    .session_check = op_session_check,
    .session_ended = op_session_ended,
    .read_did = op_read_did,
    .write_did = op_write_did,
    .make_seed = op_make_seed,
    .compute_key = op_compute_key,
    .load_attempts = op_load_attempts,
    .store_attempts = op_store_attempts,
    .routine_start = op_routine_start,
    .routine_results = op_routine_results,
    .pending_poll = op_pending_poll,
    .download_start = op_download_start,
    .download_write = op_download_write,
    .download_exit = op_download_exit,
    .reset = op_reset,
};
