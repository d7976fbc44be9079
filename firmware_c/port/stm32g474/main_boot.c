/*
 * forcehil port/stm32g474: the bootloader (flashed once with a probe at 0x08000000).
 * It runs boot_select (verification with libsodium, trial boot, rollback) and jumps to
 * the chosen slot's copy of the application, telling it the slot and the trial flag in
 * the handoff record. With no bootable slot it stays a UDS programming server on CAN
 * (node FORCEHIL_NODE_ID), so that `hil flash` can load the first image.
 */
#include <string.h>

#include "board.h"
#include "board_boot.h"
#include "boot_uds.h"
#include "forcehil_can.h"
#include "handoff.h"
#include "hw.h"
#include "regs.h"
#include "startup.h"

#ifndef FORCEHIL_NODE_ID
#define FORCEHIL_NODE_ID 1
#endif
#define RX_POLL_US 1000u

static struct hw_clock g_hwclk;
static struct hal_clock g_clock;
static struct hw_can g_hwcan;
static struct hal_can g_can;
static struct hw_flash g_hwflash;
static struct hal_flash g_flash;
static struct boot g_boot;
static struct boot_uds g_bu;
static struct uds_server g_uds;

__attribute__((noreturn)) static void jump_to(int slot)
{
    const uint32_t offset = g_boot.cfg.geo.slot_offset[slot];
    const uint32_t *vt = (const uint32_t *)(uintptr_t)BOARD_APP_VECTORS(offset, (uint32_t)slot);
    const uint32_t lo = (uint32_t)(uintptr_t)vt, hi = lo + BOARD_APP_MAX;
    if (vt[1] < lo || vt[1] >= hi) {
        hw_reset();   /* verified but not an image of this board's layout */
    }
    SCB_VTOR = lo;
    __asm volatile("dsb\n\tisb\n\tmsr msp, %0\n\tbx %1" ::"r"(vt[0]), "r"(vt[1]) : "memory");
    for (;;) {
    }
}

int main(void)
{
    hw_clock_init();
    hw_clock_hal(&g_hwclk, &g_clock);
    if (board_boot_init(&g_boot, &g_hwflash, &g_flash) != FH_OK) {
        hw_reset();
    }
    struct boot_decision d;
    (void)boot_select(&g_boot, &d);   /* on a flash error d is the fallback */
    if (d.slot != BOOT_SLOT_NONE) {
        handoff_write(d.slot, d.trial ? 1u : 0u);
        jump_to(d.slot);
    }

    const uint32_t uds_rx = FORCEHIL_CAN_UDS_REQUEST_FRAME_ID - 1u + FORCEHIL_NODE_ID;
    const uint32_t functional = UDS_FUNCTIONAL_REQUEST;
    if (hw_can_init(&g_hwcan, &g_can, uds_rx, &functional, 1u, HW_NO_IRQ) != FH_OK) {
        hw_reset();
    }
    const struct boot_uds_app app = {
        .make_seed = board_uds_make_seed, .compute_key = BOARD_UDS_TEST_KEY,
        .reset = board_uds_reset,
    };
    boot_uds_init(&g_bu, &g_boot, &app, BOOT_SLOT_NONE, false, 0u, 0u, 0u);
    const struct isotp_config link = {
        .rx_id = uds_rx, .tx_id = FORCEHIL_CAN_UDS_RESPONSE_FRAME_ID - 1u + FORCEHIL_NODE_ID,
        .padding = UDS_PADDING, .block_size = 0u, .st_min = 0u,
    };
    uint64_t now = 0u;
    (void)hal_clock_now_ns(&g_clock, &now);
    if (uds_server_init(&g_uds, &link, &g_can, &boot_uds_ops, &g_bu, now) != FH_OK) {
        hw_reset();
    }
    for (;;) {
        struct fh_can_frame f;
        const int rc = hal_can_recv(&g_can, &f, RX_POLL_US);
        (void)hal_clock_now_ns(&g_clock, &now);
        if (rc == FH_OK && f.id == UDS_FUNCTIONAL_REQUEST) {
            (void)uds_server_on_functional(&g_uds, &f, now);
        } else if (rc == FH_OK) {
            (void)uds_server_on_frame(&g_uds, &f, now);
        }
        (void)uds_server_poll(&g_uds, now);
    }
}
