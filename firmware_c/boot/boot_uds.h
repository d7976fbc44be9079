/*
 * forcehil boot: the programming side of the UDS server. Implements uds_server_ops for
 * the download of an image into the inactive slot (erase with the header as option
 * record, RequestDownload/TransferData into flash words, checkMemory, checkDependencies
 * which marks it bootable), the boot identification DIDs, the persisted SecurityAccess
 * attempts, the key from the provisioned per-device secret (SHA-256(secret || seed)),
 * provisioning (a write-once DID) and signed key updates (a routine); everything else
 * (parameter DIDs, session conditions, the seed's random source, reset) goes to the
 * application's hooks.
 */
#ifndef FH_BOOT_UDS_H
#define FH_BOOT_UDS_H

#include <stdbool.h>
#include <stdint.h>

#include "boot.h"
#include "uds_server.h"

#define BOOT_UDS_ERASE_SECTORS_PER_POLL 1u
#define BOOT_UDS_VERIFY_BYTES_PER_POLL 4096u

struct boot_uds_app {
    /* all optional; SecurityAccess fails closed: without make_seed, or without a
     * provisioned secret and without compute_key, it is refused (0x22) */
    uint8_t (*session_check)(void *ctx, uint8_t session);
    uint8_t (*read_did)(void *ctx, uint16_t did, uint8_t *out, uint16_t cap, uint16_t *len);
    uint8_t (*write_did)(void *ctx, uint16_t did, const uint8_t *data, uint16_t len);
    /* the seed from the port's random source; UDS_NRC_OK, or an NRC if it has none */
    uint8_t (*make_seed)(void *ctx, uint8_t seed[UDS_SEED_LEN]);
    /* test builds only: the key of a drive that was never provisioned (a provisioned
     * secret always takes precedence); production builds leave it NULL */
    uint8_t (*compute_key)(void *ctx, const uint8_t seed[UDS_SEED_LEN], uint8_t key[UDS_KEY_LEN]);
    void (*reset)(void *ctx, uint8_t reset_type);
    void *ctx;
};

enum boot_prog_state {
    BOOT_PROG_IDLE,
    BOOT_PROG_ERASING,
    BOOT_PROG_ERASED,
    BOOT_PROG_DOWNLOADING,
    BOOT_PROG_DOWNLOADED,
    BOOT_PROG_VERIFYING,
    BOOT_PROG_VERIFIED,
    BOOT_PROG_BOOTABLE
};

struct boot_uds {
    struct boot *boot;        /* NULL: no flash (DIDs and app hooks only) */
    struct boot_uds_app app;
    int running_slot;         /* BOOT_SLOT_NONE, 0 or 1 */
    bool running_on_trial;
    uint8_t fw_major, fw_minor, fw_patch;

    enum boot_prog_state state;
    int target;
    struct image_header hdr;  /* as announced by the erase routine */
    uint32_t erase_next;      /* sectors erased so far */
    uint32_t image_len;       /* header + payload */
    uint32_t written;         /* bytes in flash, a multiple of BOOT_RECORD_LEN */
    uint8_t stage[BOOT_RECORD_LEN];
    uint32_t stage_len;
    struct boot_verify verify;
    uint8_t last_verdict;     /* enum image_verdict */
    uint16_t pending_rid;
};

extern const struct uds_server_ops boot_uds_ops;

void boot_uds_init(struct boot_uds *u, struct boot *boot, const struct boot_uds_app *app,
                   int running_slot, bool running_on_trial, uint8_t fw_major, uint8_t fw_minor,
                   uint8_t fw_patch);

#endif
