/*
 * forcehil port/stm32g474: the drive application. Everything that touches the drive
 * runs in three interrupts of one NVIC priority, so they never preempt one another and
 * the drive needs no locks: FDCAN line 0 (RX FIFO 0: this node's SENSOR, the control
 * tick in lockstep), FDCAN line 1 (RX FIFO 1: COMMAND, UDS_REQUEST and the functional
 * UDS request) and TIM6 every period_s (watchdog, heartbeat, UDS timers; with
 * FORCEHIL_MCU_TICK_TIMER the control tick itself: the newest SENSOR is taken on the
 * timer's edge, as a drive that samples on its own clock). main sleeps between interrupts.
 */
#include <stdbool.h>
#include <string.h>

#include "board.h"
#include "board_boot.h"
#include "boot_uds.h"
#include "drive.h"
#include "drive_uds_hooks.h"
#include "forcehil_can.h"
#include "handoff.h"
#include "hw.h"
#include "params.h"
#include "regs.h"
#include "startup.h"

#ifndef FORCEHIL_NODE_ID
#define FORCEHIL_NODE_ID 1
#endif
#define DRIVE_IRQ_PRIORITY 2u

static struct hw_clock g_hwclk;
static struct hal_clock g_clock;
static struct hw_can g_hwcan;
static struct hal_can g_can;
static struct hw_flash g_hwflash;
static struct hal_flash g_flash;
static struct boot g_boot;
static struct boot_uds g_bu;
static struct uds_server g_uds;
static struct drive g_drive;
static bool g_running;
#ifdef FORCEHIL_MCU_TICK_TIMER
static struct fh_can_frame g_sensor;
static bool g_sensor_new;
#endif

static uint64_t now_ns(void)
{
    uint64_t t = 0u;
    (void)hal_clock_now_ns(&g_clock, &t);
    return t;
}

static void drain(uint32_t fifo)
{
    struct fh_can_frame f;
    hw_can_irq_ack(fifo);
    while (hw_can_take(fifo, &f) == FH_OK) {
#ifdef FORCEHIL_MCU_TICK_TIMER
        if (fifo == HW_CAN_FIFO_SENSOR) {
            g_sensor = f;
            g_sensor_new = true;
            continue;
        }
#endif
        if (g_running) {
            (void)drive_on_frame(&g_drive, f.id, f.data, f.dlc, now_ns());
        }
    }
}

void FDCAN1_IT0_IRQHandler(void)
{
    drain(HW_CAN_FIFO_SENSOR);
}

void FDCAN1_IT1_IRQHandler(void)
{
    drain(HW_CAN_FIFO_OTHER);
}

void TIM6_DAC_IRQHandler(void)
{
    TIM6_SR = 0u;
    if (!g_running) {
        return;
    }
#ifdef FORCEHIL_MCU_TICK_TIMER
    if (g_sensor_new) {
        g_sensor_new = false;
        (void)drive_on_frame(&g_drive, g_sensor.id, g_sensor.data, g_sensor.dlc, now_ns());
    }
#endif
    (void)drive_poll(&g_drive, now_ns());
}

int main(void)
{
    /* initialise with interrupts masked: the deep paths of start-up (the self-test's
     * flash writes) and of the interrupts never stack up (budget.py --masked-init) */
    __asm volatile("cpsid i" ::: "memory");
    hw_clock_init();
    hw_clock_hal(&g_hwclk, &g_clock);
    int32_t slot = BOOT_SLOT_NONE;
    uint32_t trial = 0u;
    const bool from_boot = handoff_take(&slot, &trial) != 0;
    if (board_boot_init(&g_boot, &g_hwflash, &g_flash) != FH_OK || !from_boot) {
        hw_reset();   /* not started by the bootloader: let it choose */
    }

    struct drive_config cfg;
    memset(&cfg, 0, sizeof cfg);
    params_defaults(&cfg.params);
    cfg.node_id = FORCEHIL_NODE_ID;
    cfg.fw_major = FW_VERSION_MAJOR;
    cfg.fw_minor = FW_VERSION_MINOR;
    cfg.fw_patch = FW_VERSION_PATCH;

    uint32_t sensor_id = 0u, cmd_id = 0u;
    (void)frames_id(FRAMES_MSG_SENSOR, FORCEHIL_NODE_ID, &sensor_id);
    (void)frames_id(FRAMES_MSG_COMMAND, FORCEHIL_NODE_ID, &cmd_id);
    const uint32_t uds_rx = FORCEHIL_CAN_UDS_REQUEST_FRAME_ID - 1u + FORCEHIL_NODE_ID;
    const uint32_t others[3] = { cmd_id, uds_rx, UDS_FUNCTIONAL_REQUEST };
    if (hw_can_init(&g_hwcan, &g_can, sensor_id, others, 3u, DRIVE_IRQ_PRIORITY) != FH_OK ||
        drive_init(&g_drive, &cfg, &g_can, &g_clock) != FH_OK) {
        hw_reset();   /* the self-test failed: on trial, the bootloader rolls back */
    }
    const uint64_t t0 = now_ns();
    const struct boot_uds_app app = {
        .session_check = drive_hook_session_check, .read_did = drive_hook_read_did,
        .write_did = drive_hook_write_did, .make_seed = board_uds_make_seed,
        .compute_key = BOARD_UDS_TEST_KEY, .reset = board_uds_reset, .ctx = &g_drive,
    };
    boot_uds_init(&g_bu, &g_boot, &app, slot, trial != 0u, FW_VERSION_MAJOR, FW_VERSION_MINOR,
                  FW_VERSION_PATCH);
    const struct isotp_config link = {
        .rx_id = uds_rx, .tx_id = FORCEHIL_CAN_UDS_RESPONSE_FRAME_ID - 1u + FORCEHIL_NODE_ID,
        .padding = UDS_PADDING, .block_size = 0u, .st_min = 0u,
    };
    if (uds_server_init(&g_uds, &link, &g_can, &boot_uds_ops, &g_bu, t0) == FH_OK) {
        drive_attach_uds(&g_drive, &g_uds);
    }
    (void)drive_start(&g_drive, t0);
    if (trial != 0u) {
        /* self-test passed (parameters, CAN, control core up, first STATUS queued) */
        g_bu.running_on_trial = boot_confirm(&g_boot, slot) != FH_OK;
    }
    /* the timer runs at the control period (55.6 us rounds to 56 us: the watchdog and
     * the heartbeat only need it near; in timer mode the plant follows the drive) */
    const uint32_t period_us = (uint32_t)(g_drive.core_cfg.period_s * 1e6f + 0.5f);
    g_running = true;
    if (hw_tick_timer_start(period_us, DRIVE_IRQ_PRIORITY) != FH_OK) {
        hw_reset();
    }
    __asm volatile("cpsie i" ::: "memory");
    for (;;) {
        __asm volatile("wfi");
    }
}
