/*
 * forcehil port/linux: the boot stage and the board glue for a flash file.
 *
 * The process first started (`forcehil-fw ... --flash FILE`) is the boot stage, the
 * part that a microcontroller keeps in its boot sector: it verifies the slots, picks
 * one (boot_select: trial, rollback), copies that slot's payload, itself a forcehil-fw
 * executable, into an anonymous file and execs it with the same arguments. The
 * environment tells the image which slot it runs from (FORCEHIL_BOOT_SLOT) and whether
 * on trial; the image confirms itself after its self-test. ECUReset execs the boot
 * stage again (FORCEHIL_BOOT_STAGE), in the same process: same pid, new image.
 * With no bootable slot, the boot stage runs its own built-in firmware.
 */
#ifndef FH_BOOT_STAGE_H
#define FH_BOOT_STAGE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "boot.h"
#include "flash_file.h"

/* Flash map of the Linux board: 4 KiB sectors, 8-byte words, BOOT_META_SECTORS metadata
 * sectors, two 512 KiB slots. */
#define BOARD_SECTOR_SIZE 4096u
#define BOARD_WORD_SIZE 8u
#define BOARD_META_OFFSET 0u
#define BOARD_SLOT_SIZE (512u * 1024u)
#define BOARD_SLOT_A (BOOT_META_SECTORS * BOARD_SECTOR_SIZE)
#define BOARD_SLOT_B (BOARD_SLOT_A + BOARD_SLOT_SIZE)
#define BOARD_FLASH_SIZE (BOARD_SLOT_B + BOARD_SLOT_SIZE)

struct boot_stage {
    struct flash_file ff;
    struct hal_flash flash;
    struct boot boot;
    int slot;        /* running slot, BOOT_SLOT_NONE for the built-in image */
    bool trial;
};

/**
 * Open the flash file and the boot context. If this process is the boot stage (no
 * FORCEHIL_BOOT_SLOT in the environment), choose an image and exec it: this call
 * returns only to run the built-in image (no bootable slot, or exec failed).
 * @retval 0 bs is ready (bs->slot says what runs)
 * @retval other could not open the flash file or set up crypto (detail says why)
 */
int boot_stage_enter(struct boot_stage *bs, const char *flash_path, char **argv, char *detail,
                     size_t detail_len);

/** Confirm the running image (after the self-test). @retval as boot_confirm */
int boot_stage_confirm(struct boot_stage *bs);

/** ECUReset: exec the boot stage with argv. Returns only if exec failed. */
void boot_stage_reset(char **argv);

#endif
