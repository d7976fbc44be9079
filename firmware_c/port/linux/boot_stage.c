#define _GNU_SOURCE   /* memfd_create, fexecve */
#include "boot_stage.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "crypto_sodium.h"

#ifndef FORCEHIL_BOARD_ID
#define FORCEHIL_BOARD_ID 0x46480001u
#endif
#if !defined(FORCEHIL_PUBKEYS) || !defined(FORCEHIL_N_PUBKEYS)
#error "FORCEHIL_PUBKEYS and FORCEHIL_N_PUBKEYS (cmake/trusted_keys.cmake) must be set by the build"
#endif

#define ENV_SLOT "FORCEHIL_BOOT_SLOT"
#define ENV_TRIAL "FORCEHIL_BOOT_TRIAL"
#define ENV_STAGE "FORCEHIL_BOOT_STAGE"

extern char **environ;

static const uint8_t g_pubkeys[FORCEHIL_N_PUBKEYS][BOOT_PUBKEY_LEN] = { FORCEHIL_PUBKEYS };

/* Copy the payload of a slot into an anonymous file and exec it; returns on failure. */
static void exec_slot(struct boot_stage *bs, const struct boot_decision *d, char **argv)
{
    const int fd = memfd_create("forcehil-image", MFD_CLOEXEC);
    if (fd < 0) {
        perror("forcehil-fw boot: memfd_create");
        return;
    }
    uint8_t buf[4096];
    const uint32_t base = bs->boot.cfg.geo.slot_offset[d->slot] + IMAGE_HEADER_SIZE;
    for (uint32_t done = 0; done < d->hdr.payload_len;) {
        uint32_t n = d->hdr.payload_len - done;
        n = n < sizeof buf ? n : (uint32_t)sizeof buf;
        if (hal_flash_read(&bs->flash, base + done, buf, n) != FH_OK ||
            write(fd, buf, n) != (ssize_t)n) {
            fprintf(stderr, "forcehil-fw boot: cannot copy slot %c\n", 'A' + d->slot);
            close(fd);
            return;
        }
        done += n;
    }
    char stage[PATH_MAX];
    const ssize_t n = readlink("/proc/self/exe", stage, sizeof stage - 1u);
    if (getenv(ENV_STAGE) == NULL && n > 0) {
        stage[n] = '\0';
        setenv(ENV_STAGE, stage, 1);
    }
    char slot[2] = { (char)('0' + d->slot), '\0' };
    setenv(ENV_SLOT, slot, 1);
    setenv(ENV_TRIAL, d->trial ? "1" : "0", 1);
    fprintf(stderr, "forcehil-fw boot: slot %c, version %u.%u.%u%s\n", 'A' + d->slot,
            d->hdr.fw_major, d->hdr.fw_minor, d->hdr.fw_patch, d->trial ? " (trial)" : "");
    flash_file_close(&bs->ff);
    fexecve(fd, argv, environ);
    fprintf(stderr, "forcehil-fw boot: exec of slot %c failed: %s\n", 'A' + d->slot,
            strerror(errno));
    close(fd);
}

static int open_flash(struct boot_stage *bs, const char *path, char *detail, size_t detail_len)
{
    int err = flash_file_open(&bs->ff, &bs->flash, path, BOARD_FLASH_SIZE, BOARD_SECTOR_SIZE,
                              BOARD_WORD_SIZE, detail, detail_len);
    if (err != FH_OK) {
        return err;
    }
    struct boot_crypto crypto;
    if (crypto_sodium_init(&crypto) != FH_OK) {
        (void)snprintf(detail, detail_len, "libsodium failed to initialize");
        return FH_ERR_IO;
    }
    struct boot_config cfg = {
        .geo = { .sector_size = BOARD_SECTOR_SIZE, .meta_offset = BOARD_META_OFFSET,
                 .slot_offset = { BOARD_SLOT_A, BOARD_SLOT_B }, .slot_size = BOARD_SLOT_SIZE },
        .board_id = FORCEHIL_BOARD_ID, .n_keys = FORCEHIL_N_PUBKEYS,
    };
    memcpy(cfg.pubkeys, g_pubkeys, sizeof g_pubkeys);
    return boot_init(&bs->boot, &cfg, &bs->flash, &crypto);
}

int boot_stage_enter(struct boot_stage *bs, const char *flash_path, char **argv, char *detail,
                     size_t detail_len)
{
    memset(bs, 0, sizeof *bs);
    bs->slot = BOOT_SLOT_NONE;
    int err = open_flash(bs, flash_path, detail, detail_len);
    if (err != FH_OK) {
        return err;
    }
    const char *env_slot = getenv(ENV_SLOT);
    if (env_slot != NULL) {
        /* We are the image the boot stage chose. */
        bs->slot = (env_slot[0] == '0' || env_slot[0] == '1') ? env_slot[0] - '0' : BOOT_SLOT_NONE;
        const char *t = getenv(ENV_TRIAL);
        bs->trial = bs->slot != BOOT_SLOT_NONE && t != NULL && t[0] == '1';
        return FH_OK;
    }
    struct boot_decision d;
    (void)boot_select(&bs->boot, &d);
    if (d.slot != BOOT_SLOT_NONE) {
        exec_slot(bs, &d, argv);
        /* exec failed: the flash was closed; reopen and run the built-in image */
        err = open_flash(bs, flash_path, detail, detail_len);
        if (err != FH_OK) {
            return err;
        }
    }
    fprintf(stderr, "forcehil-fw boot: no bootable slot, running the built-in image\n");
    setenv(ENV_SLOT, "none", 1);
    bs->slot = BOOT_SLOT_NONE;
    return FH_OK;
}

int boot_stage_confirm(struct boot_stage *bs)
{
    if (bs->slot == BOOT_SLOT_NONE || !bs->trial) {
        return FH_OK;
    }
    const int err = boot_confirm(&bs->boot, bs->slot);
    if (err == FH_OK) {
        bs->trial = false;
        setenv(ENV_TRIAL, "0", 1);
    }
    return err;
}

void boot_stage_reset(char **argv)
{
    const char *stage = getenv(ENV_STAGE);
    unsetenv(ENV_SLOT);
    unsetenv(ENV_TRIAL);
    if (stage != NULL) {
        execv(stage, argv);
    } else {
        execv("/proc/self/exe", argv);
    }
    perror("forcehil-fw: reset (exec of the boot stage) failed");
}
