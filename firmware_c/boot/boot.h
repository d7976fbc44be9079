/*
 * forcehil boot: image header, A/B slots, verification, the boot decision (trial boot,
 * confirm, rollback), anti-rollback counter and the persisted SecurityAccess attempts,
 * all on a hal_flash with real-part rules (sector erase, word writes, only erased cells
 * written). No OS, no allocation; crypto comes through boot_crypto_ops.
 *
 * Flash map (struct boot_geometry): BOOT_META_SECTORS metadata sectors at meta_offset
 * (SecurityAccess attempt log, anti-rollback log, the device's provisioned identity and
 * secret, and two sectors of signed key updates used in turn), then slot A and slot B. The last sector of a slot is
 * its trailer: three one-word records, each written once after an erase:
 *   BOOTABLE(gen)  the image was downloaded and verified (gen orders the two slots)
 *   TRIAL          the boot stage started it once on trial
 *   CONFIRMED      the image confirmed itself after its self-test
 * A slot with TRIAL but no CONFIRMED failed its first boot: the next reset skips it.
 * A torn record write never looks like a valid record (see boot.c), so a reset at any
 * point leaves either the old or the new image bootable.
 */
#ifndef FH_BOOT_H
#define FH_BOOT_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "image_layout.h"
#include "uds_ids.h"

#define BOOT_SLOTS 2
#define BOOT_SLOT_NONE (-1)          /* the built-in image of the boot stage */
#define BOOT_PUBKEY_LEN 32u
#define BOOT_SIG_LEN 64u
#define BOOT_SHA256_LEN 32u
#define BOOT_RECORD_LEN 8u
#define BOOT_MAX_KEYS 4u             /* built-in trusted public keys */
#define BOOT_META_SECTORS 5u
#define BOOT_SECRET_LEN UDS_SECRET_LEN
#define BOOT_DEVICE_ID_LEN UDS_DEVICE_ID_LEN

struct boot_crypto_ops {
    /* mandatory: streaming SHA-256 (one at a time) and Ed25519 verification of
     * head[0:head_len] followed by flash[offset : offset + len]; 0 if valid */
    void (*sha256_begin)(void *ctx);
    void (*sha256_update)(void *ctx, const uint8_t *data, uint32_t len);
    void (*sha256_end)(void *ctx, uint8_t out[BOOT_SHA256_LEN]);
    int (*ed25519_verify)(void *ctx, const uint8_t sig[BOOT_SIG_LEN],
                          const uint8_t pk[BOOT_PUBKEY_LEN], const uint8_t *head,
                          uint32_t head_len, const struct hal_flash *fl, uint32_t offset,
                          uint32_t len);
};

struct boot_crypto { const struct boot_crypto_ops *ops; void *ctx; };

struct boot_geometry {
    uint32_t sector_size;      /* erase unit */
    uint32_t meta_offset;      /* BOOT_META_SECTORS sectors */
    uint32_t slot_offset[BOOT_SLOTS];
    uint32_t slot_size;        /* multiple of sector_size; the last sector is the trailer */
};

struct boot_config {
    struct boot_geometry geo;
    uint32_t board_id;
    /* the trusted public keys built into the boot stage (1..BOOT_MAX_KEYS); an image names
     * its signer by key id (image.toml), a signed key update can revoke any of them */
    uint8_t n_keys;
    uint8_t pubkeys[BOOT_MAX_KEYS][BOOT_PUBKEY_LEN];
};

/* The revocation list in force: the valid key update of the highest seq (seq 0, none
 * revoked, before the first). */
struct boot_revocation {
    uint32_t seq;
    uint16_t n_revoked;
    uint32_t revoked[KEY_UPDATE_MAX_REVOKED];
};

struct boot {
    struct boot_config cfg;
    struct hal_flash flash;
    struct boot_crypto crypto;
    uint32_t key_ids[BOOT_MAX_KEYS];   /* of cfg.pubkeys, computed by boot_init */
};

struct image_header {
    uint32_t magic;
    uint16_t header_version, header_size;
    uint32_t board_id;
    uint8_t fw_major, fw_minor, fw_patch, flags;
    uint32_t rollback_counter;
    uint32_t payload_len;
    uint8_t payload_sha256[BOOT_SHA256_LEN];
    uint32_t key_id;
    uint8_t signature[BOOT_SIG_LEN];
    uint8_t raw[IMAGE_HEADER_SIZE];
};

struct boot_slot_state {
    bool bootable;   /* BOOTABLE record valid */
    uint16_t gen;
    bool trial;      /* TRIAL word not erased (a torn one counts: fail safe) */
    bool confirmed;
};

struct boot_decision {
    int slot;        /* 0, 1 or BOOT_SLOT_NONE */
    bool trial;      /* booted on trial: the image must call boot_confirm() */
    struct image_header hdr;
};

/* Incremental verification of one slot, so that a UDS routine can answer 0x78 and
 * hash a few sectors per poll. */
struct boot_verify {
    int slot;
    struct image_header hdr;
    uint32_t hashed;
    enum image_verdict verdict;
    bool done;
};

/**
 * @retval 0 ready
 * @retval FH_ERR_INVAL NULL argument, missing crypto op, no trusted key (or more than
 *         BOOT_MAX_KEYS), or a geometry that does not fit
 */
int boot_init(struct boot *b, const struct boot_config *cfg, const struct hal_flash *fl,
              const struct boot_crypto *crypto);

/** Largest image (header + payload) a slot takes. */
uint32_t boot_slot_capacity(const struct boot *b);

/** Parse a header; checks only what needs no context (magic, version, size). */
enum image_verdict image_header_parse(const uint8_t raw[IMAGE_HEADER_SIZE],
                                      struct image_header *h);

/** What the header alone tells against this drive: board, size, rollback, unsigned, and
 *  whether its key id is trusted and not revoked. */
enum image_verdict boot_check_header(const struct boot *b, const struct image_header *h,
                                     uint32_t rollback_min);

/** @retval 0 *st filled @retval other the flash's error */
int boot_slot_state(const struct boot *b, int slot, struct boot_slot_state *st);

void boot_verify_begin(const struct boot *b, struct boot_verify *v, int slot,
                       uint32_t rollback_min);
/** Hash up to max_bytes more; the signature check runs with the last step. @return done */
bool boot_verify_step(const struct boot *b, struct boot_verify *v, uint32_t max_bytes);
/** The whole verification at once. */
enum image_verdict boot_verify_slot(const struct boot *b, int slot, uint32_t rollback_min,
                                    struct image_header *out);

/**
 * Choose the image to run: a verified new image (BOOTABLE, never tried) newer than the
 * confirmed one is marked TRIAL and chosen; else the newest confirmed image that
 * verifies; else BOOT_SLOT_NONE.
 * @retval 0 *out filled
 * @retval other a flash error while writing TRIAL (*out is then the fallback)
 */
int boot_select(const struct boot *b, struct boot_decision *out);

/**
 * The running image passed its self-test: write CONFIRMED (if not yet) and raise the
 * anti-rollback counter to the image's.
 * @retval 0 done @retval FH_ERR_INVAL bad slot @retval other the flash's error
 */
int boot_confirm(const struct boot *b, int slot);

/** Write BOOTABLE(gen) in the slot's trailer. @retval 0 @retval other flash error */
int boot_mark_bootable(const struct boot *b, int slot, uint16_t gen);

/** The gen a newly downloaded image gets: newer than any bootable slot. */
uint16_t boot_next_gen(const struct boot *b);

/** @retval 0 *out = the anti-rollback counter (0 if never raised) */
int boot_rollback_min(const struct boot *b, uint32_t *out);
int boot_rollback_raise(const struct boot *b, uint32_t value);

/** SecurityAccess failed-attempt log (survives resets). */
uint8_t boot_attempts_load(const struct boot *b);
int boot_attempts_store(const struct boot *b, uint8_t attempts);

/** The revocation list in force (a flash error reads as "every key revoked": fail safe).
 *  @retval 0 *out filled @retval other the flash's error */
int boot_revocation_load(const struct boot *b, struct boot_revocation *out);

/** Index into cfg.pubkeys of a trusted key id, -1 if none. */
int boot_key_index(const struct boot *b, uint32_t key_id);

/** Check a signed key update (image.toml [key_update]) against the drive and store it.
 *  @return IMAGE_VERDICT_OK (stored), or why it was refused: BAD_MAGIC,
 *  BAD_HEADER_VERSION, WRONG_BOARD, UNKNOWN_KEY, REVOKED_KEY (signer), BAD_SIGNATURE,
 *  STALE_UPDATE, LAST_KEY, FLASH_ERROR */
enum image_verdict boot_key_update(const struct boot *b, const uint8_t upd[KEY_UPDATE_SIZE]);

/** Whether the device identity and secret were provisioned (a torn write reads as not).
 *  device_id / secret may be NULL. @retval 1 yes @retval 0 no @retval <0 flash error */
int boot_provisioned(const struct boot *b, uint8_t device_id[BOOT_DEVICE_ID_LEN],
                     uint8_t secret[BOOT_SECRET_LEN]);

/** Write the device identity and secret, once.
 *  @retval 0 written @retval FH_ERR_STATE already provisioned @retval other flash error */
int boot_provision(const struct boot *b, const uint8_t device_id[BOOT_DEVICE_ID_LEN],
                   const uint8_t secret[BOOT_SECRET_LEN]);

/** Erase one sector of a slot (index from the slot start). */
int boot_erase_slot_sector(const struct boot *b, int slot, uint32_t sector);
uint32_t boot_slot_sectors(const struct boot *b);

#endif
