/*
 * forcehil port/stm32g474: the board's flash and RAM map, the one place these numbers
 * live. The C sources include it; the linker scripts are run through the C
 * preprocessor with it (memory.ld.in), so code and link agree by construction.
 * No C declarations here, only #defines with plain integer literals.
 *
 * STM32G474xE in single-bank mode (DBANK = 0): 512 KiB flash in 128 pages of 4 KiB,
 * programmed by 64-bit double words; 128 KiB SRAM (SRAM1 80 KiB, SRAM2 16 KiB and
 * CCM SRAM 32 KiB, contiguous at 0x20000000 through CCM's alias).
 */
#ifndef FH_BOARD_STM32G474_H
#define FH_BOARD_STM32G474_H

#define BOARD_FLASH_BASE 0x08000000
#define BOARD_FLASH_SIZE 0x80000            /* 512 KiB */
#define BOARD_PAGE_SIZE 0x1000              /* erase unit, 4 KiB */
#define BOARD_WORD_SIZE 8                   /* program unit, a double word */

/* offsets from BOARD_FLASH_BASE */
#define BOARD_BOOT_OFFSET 0x0               /* bootloader, flashed once by probe */
#define BOARD_BOOT_SIZE 0xA000              /* 40 KiB: libsodium's Ed25519 alone is 13 KiB */
#define BOARD_META_OFFSET 0xA000            /* 5 pages (BOOT_META_SECTORS): SecurityAccess and
                                               anti-rollback logs, provisioned secret, key updates */
#define BOARD_PARAMS_OFFSET 0xF000          /* 1 page: reserved for persisted drive parameters */
#define BOARD_SLOT_A_OFFSET 0x10000
#define BOARD_SLOT_SIZE 0x37000             /* 220 KiB; the last page is the trailer */
#define BOARD_SLOT_B_OFFSET 0x47000         /* BOARD_SLOT_A_OFFSET + BOARD_SLOT_SIZE */
                                            /* ends at 0x7E000: the last 2 pages are spare */

/*
 * An image must run from whichever slot it is downloaded into, and the part executes
 * in place, so the payload carries the application twice, linked for slot A and for
 * slot B (see README). Copy k starts at payload offset BOARD_APP_PAD + k * BOARD_APP_MAX:
 * the 128-byte image header plus the pad puts each vector table on a 512-byte boundary
 * (VTOR alignment for 118 vectors).
 */
#define BOARD_APP_PAD 0x180                 /* 512 - IMAGE_HEADER_SIZE */
#define BOARD_APP_MAX 0x10000               /* 64 KiB: the application's flash budget */
#define BOARD_APP_VECTORS(slot_offset, copy) \
    (BOARD_FLASH_BASE + (slot_offset) + 0x200 + (copy) * BOARD_APP_MAX)

#define BOARD_RAM_BASE 0x20000000
#define BOARD_RAM_SIZE 0x20000              /* 128 KiB */
/* The first 32 bytes of RAM are not initialised by either image: the bootloader leaves
 * the running slot and the trial flag there for the application. */
#define BOARD_HANDOFF_SIZE 0x20

#define BOARD_STACK_SIZE 0x1800             /* 6 KiB main stack (MSP) for main and the ISRs */

#define BOARD_SYSCLK_HZ 170000000           /* PLL from HSI16, range 1 boost mode */
#define BOARD_CAN_BITRATE 1000000

#endif
