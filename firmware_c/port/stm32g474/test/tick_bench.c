/*
 * The tick budget, on the target CPU under QEMU with -icount shift=0 (one virtual
 * nanosecond per instruction; `make mcu-tick` runs it): the instructions of one control
 * tick, drive_on_frame() on a SENSOR frame (decode, DOB, RFOB, force control, ACTUATION
 * encode and send, and TELEMETRY/STATUS on the ticks they are due), counted with SysTick.
 * SysTick's rate against instructions is calibrated on a loop of known length, so the
 * board's clock setting does not matter. The cycle estimate uses the CPI assumptions
 * printed with it (see the port's README).
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "can_fake.h"
#include "drive.h"
#include "frames.h"
#include "params.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define NODE 1u
#define WARMUP 200u
#define TICKS 4000u
#define CALIBRATION_LOOPS 1000000u
#define PART_HZ 170e6
#define ISR_CYCLES 40.0        /* entry/exit (12 + 12), FPU lazy stacking, FIFO read */
#define CPI_TYPICAL 1.25       /* from flash with the ART cache hitting: loads 2, FPU 1 */
#define CPI_WORST 2.0          /* every load and branch stalls, cache misses */

static struct can_fake fake;
static struct clock_fake clk;
static struct drive drv;

static uint32_t now_counts(void)
{
    return SYST_CVR;
}

/* SysTick counts down, 24 bits */
static uint32_t elapsed(uint32_t t0, uint32_t t1)
{
    return (t0 - t1) & 0xFFFFFFu;
}

static double counts_per_insn(void)
{
    const uint32_t t0 = now_counts();
    uint32_t n = CALIBRATION_LOOPS;
    /* 2 instructions an iteration: subs, bne */
    __asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n)::"cc");
    const uint32_t t1 = now_counts();
    return (double)elapsed(t0, t1) / (2.0 * CALIBRATION_LOOPS);
}

static void feed_sensor(uint32_t tick, int64_t pos_raw)
{
    struct fh_can_frame f;
    const struct frames_sensor s = { .tick = tick, .pos_raw = pos_raw };
    (void)frames_pack_sensor(&f, NODE, &s);
    (void)drive_on_frame(&drv, f.id, f.data, f.dlc, clk.now_ns);
}

static int bench(float period_s, int lead)
{
    struct hal_can can;
    struct hal_clock hc;
    can_fake_init(&fake, &can);
    clock_fake_init(&clk, &hc, 1000000000ull);
    struct drive_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.node_id = NODE;
    params_defaults(&cfg.params);
    cfg.params.values[PARAM_PERIOD_S] = period_s;
    cfg.params.values[PARAM_LEAD_ENABLED] = (float)lead;
    if (drive_init(&drv, &cfg, &can, &hc) != FH_OK || drive_start(&drv, clk.now_ns) != FH_OK) {
        printf("drive_init refused the parameters\n");
        return 1;
    }
    struct fh_can_frame f;
    const struct frames_command c = { .mode = FRAMES_MODE_FORCE, .force_cmd_n = 0.1f };
    (void)frames_pack_command(&f, NODE, &c);
    (void)drive_on_frame(&drv, f.id, f.data, f.dlc, clk.now_ns);

    const double k = counts_per_insn();
    const uint32_t empty0 = now_counts(), empty1 = now_counts();
    const double overhead = (double)elapsed(empty0, empty1);
    double sum = 0.0, lo = 1e30, hi = 0.0;
    const uint64_t step_ns = (uint64_t)(period_s * 1e9f);
    for (uint32_t t = 1; t <= WARMUP + TICKS; t++) {
        clk.now_ns += step_ns;
        const int64_t pos = (int64_t)(t % 50u) * 1000;   /* a moving position, 10 nm steps */
        const uint32_t t0 = now_counts();
        feed_sensor(t, pos);
        const uint32_t t1 = now_counts();
        const double insns = ((double)elapsed(t0, t1) - overhead) / k;
        if (t > WARMUP) {
            sum += insns;
            lo = insns < lo ? insns : lo;
            hi = insns > hi ? insns : hi;
        }
    }
    if (drv.state != FRAMES_STATE_ENABLED) {
        printf("the drive left ENABLED (state %d, fault %d): not a control tick\n",
               (int)drv.state, (int)drv.fault);
        return 1;
    }
    const double mean = sum / TICKS;
    const double ts_us = (double)period_s * 1e6;
    if (k <= 0.0) {
        printf("SysTick did not count: run under qemu-system-arm -icount shift=0\n");
        return 1;
    }
    printf("Ts = %.1f us, lead %s: %u ticks, instructions per tick min %.0f mean %.0f "
           "max %.0f (+-%.0f; telemetry every %u, status every %u ticks)\n",
           ts_us, lead ? "on" : "off", TICKS, lo, mean, hi, 1.0 / k,
           (unsigned)drv.telemetry_decimation, (unsigned)drv.status_decimation);
    const double cpis[2] = { CPI_TYPICAL, CPI_WORST };
    for (int i = 0; i < 2; i++) {
        const double cyc = hi * cpis[i] + ISR_CYCLES;
        const double us = cyc / PART_HZ * 1e6;
        printf("  worst tick at CPI %.2f (+%.0f ISR cycles): %.0f cycles = %.1f us at 170 MHz: "
               "%.0f %% of 55.6 us (margin %.1f us), %.0f %% of 100 us (margin %.1f us)\n",
               cpis[i], ISR_CYCLES, cyc, us, 100.0 * us / 55.6, 55.6 - us, us, 100.0 - us);
    }
    return 0;
}

int main(void)
{
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u;   /* enable, processor clock, no interrupt */
    int rc = bench(1e-4f, 0);
    rc |= bench(1e-4f, 1);
    rc |= bench(55.6e-6f, 1);
    return rc;
}
