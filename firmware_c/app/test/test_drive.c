/* drive state machine on the fake port: frames in, frames out, simulated time. */
#include <string.h>

#include "can_fake.h"
#include "drive.h"
#include "fh_err.h"
#include "fh_test.h"

#define NODE 3u
#define MS 1000000ull

static struct can_fake fake;
static struct clock_fake clk;
static struct drive drv;
static uint8_t next_seq;   /* the host's COMMAND counter: command() advances it */

static void setup(uint64_t watchdog_timeout_ns)
{
    struct hal_can can;
    struct hal_clock hc;
    can_fake_init(&fake, &can);
    clock_fake_init(&clk, &hc, 1000 * MS);
    clk.auto_step_ns = 1500;   /* every clock read advances 1.5 us: exec time is visible */
    struct drive_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.node_id = NODE;
    params_defaults(&cfg.params);
    cfg.params.values[PARAM_STATUS_DECIMATION] = 4.0f;
    cfg.params.values[PARAM_TELEMETRY_DECIMATION] = 2.0f;
    cfg.watchdog_timeout_ns = watchdog_timeout_ns;
    cfg.fw_major = 1;
    cfg.fw_minor = 2;
    cfg.fw_patch = 3;
    next_seq = 1;
    CHECK_EQ_INT(drive_init(&drv, &cfg, &can, &hc), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_BOOT);
}

static uint32_t id_of(enum frames_msg m)
{
    uint32_t id = 0;
    (void)frames_id(m, NODE, &id);
    return id;
}

static int sensor(uint32_t tick, int64_t pos_raw, uint64_t now)
{
    struct fh_can_frame f;
    const struct frames_sensor s = { .tick = tick, .pos_raw = pos_raw };
    CHECK_EQ_INT(frames_pack_sensor(&f, NODE, &s), FH_OK);
    return drive_on_frame(&drv, f.id, f.data, f.dlc, now);
}

static int command_seq(uint8_t mode, bool clear, float force_n, uint8_t seq, uint64_t now)
{
    struct fh_can_frame f;
    const struct frames_command c = { .mode = mode, .clear_fault = clear, .seq = seq,
                                      .force_cmd_n = force_n };
    CHECK_EQ_INT(frames_pack_command(&f, NODE, &c), FH_OK);
    return drive_on_frame(&drv, f.id, f.data, f.dlc, now);
}

static int command(uint8_t mode, bool clear, float force_n, uint64_t now)
{
    return command_seq(mode, clear, force_n, next_seq++, now);
}

/* Next sent frame must be msg; returns it. */
static struct fh_can_frame expect(enum frames_msg m)
{
    struct fh_can_frame f;
    memset(&f, 0, sizeof f);
    const int got = can_fake_take(&fake, &f);
    CHECK_EQ_INT(got, FH_OK);
    if (got == FH_OK) {
        CHECK_EQ_INT(f.id, id_of(m));
    }
    return f;
}

static struct frames_status expect_status(uint8_t state, uint8_t fault)
{
    struct fh_can_frame f = expect(FRAMES_MSG_STATUS);
    struct frames_status st;
    memset(&st, 0, sizeof st);
    CHECK_EQ_INT(frames_unpack_status(&f, NODE, &st), FH_OK);
    CHECK_EQ_INT(st.state, state);
    CHECK_EQ_INT(st.fault_code, fault);
    expect(FRAMES_MSG_STATUS_COUNTERS);
    return st;
}

static struct frames_actuation expect_act(uint32_t tick, uint8_t state)
{
    struct fh_can_frame f = expect(FRAMES_MSG_ACTUATION);
    struct frames_actuation a;
    memset(&a, 0, sizeof a);
    CHECK_EQ_INT(frames_unpack_actuation(&f, NODE, &a), FH_OK);
    CHECK_EQ_INT(a.tick, tick);
    CHECK_EQ_INT(a.state, state);
    return a;
}

static void drain(void)
{
    struct fh_can_frame f;
    while (can_fake_take(&fake, &f) == FH_OK) {
    }
}

static struct frames_status_counters counters_now(void)
{
    /* force a STATUS with the wall heartbeat */
    drain();
    drv.last_status_ns = 0;
    drv.last_sensor_ns = 0;
    const enum frames_state s = drv.state;
    CHECK_EQ_INT(drive_poll(&drv, clk.now_ns), FH_OK);
    (void)s;
    expect(FRAMES_MSG_STATUS);
    struct fh_can_frame f = expect(FRAMES_MSG_STATUS_COUNTERS);
    struct frames_status_counters c;
    memset(&c, 0, sizeof c);
    CHECK_EQ_INT(frames_unpack_status_counters(&f, NODE, &c), FH_OK);
    return c;
}

static void test_boot_idle_status(void)
{
    setup(0);
    CHECK_EQ_INT(drive_start(&drv, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_IDLE);
    const struct frames_status st = expect_status(FRAMES_STATE_IDLE, FRAMES_FAULT_NONE);
    CHECK_EQ_INT(st.fw_major, 1);
    CHECK_EQ_INT(st.fw_minor, 2);
    CHECK_EQ_INT(st.fw_patch, 3);
    CHECK_EQ_INT(drive_start(&drv, clk.now_ns), FH_ERR_STATE);
    /* wall heartbeat every 100 ms while no SENSOR comes */
    CHECK_EQ_INT(drive_poll(&drv, clk.now_ns + 50 * MS), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_EQ_INT(drive_poll(&drv, clk.now_ns + 100 * MS), FH_OK);
    const struct frames_status st2 = expect_status(FRAMES_STATE_IDLE, FRAMES_FAULT_NONE);
    CHECK_EQ_INT(st2.heartbeat, (uint8_t)(st.heartbeat + 1u));
    /* other nodes' frames are ignored */
    struct fh_can_frame f;
    const struct frames_sensor s = { .tick = 1, .pos_raw = 0 };
    CHECK_EQ_INT(frames_pack_sensor(&f, NODE + 1u, &s), FH_OK);
    CHECK_EQ_INT(drive_on_frame(&drv, f.id, f.data, f.dlc, clk.now_ns), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
}

static void test_idle_sensor_and_enable(void)
{
    setup(0);
    (void)drive_start(&drv, clk.now_ns);
    drain();
    /* IDLE: ACTUATION with 0, state IDLE, then telemetry (decimation 2), then STATUS (4) */
    CHECK_EQ_INT(sensor(10, 123456789, clk.now_ns), FH_OK);
    struct frames_actuation a = expect_act(10, FRAMES_STATE_IDLE);
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
    expect(FRAMES_MSG_TELEMETRY_FORCE);
    expect(FRAMES_MSG_TELEMETRY_CTRL);
    expect_status(FRAMES_STATE_IDLE, FRAMES_FAULT_NONE);
    CHECK_EQ_INT(sensor(11, 123456789, clk.now_ns), FH_OK);
    expect_act(11, FRAMES_STATE_IDLE);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);

    /* enable: STATUS at once */
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 0.1f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    expect_status(FRAMES_STATE_ENABLED, FRAMES_FAULT_NONE);
    /* first SENSOR latches: x = 0, F_hat = 0 -> a_ref = Cf F_cmd, i = Mn a / Ktn */
    CHECK_EQ_INT(sensor(12, 123456789, clk.now_ns), FH_OK);
    a = expect_act(12, FRAMES_STATE_ENABLED);
    CHECK_NEAR(a.i_ref_a, 1.0 * 1.5 * 0.1 / 15.0, 1e-7);
    CHECK_EQ_INT(a.saturated, 0);
    struct fh_can_frame f = expect(FRAMES_MSG_TELEMETRY_FORCE);
    f = expect(FRAMES_MSG_TELEMETRY_CTRL);
    struct frames_telemetry_ctrl tc;
    CHECK_EQ_INT(frames_unpack_telemetry_ctrl(&f, NODE, &tc), FH_OK);
    CHECK_NEAR(tc.acc_ref_m_per_s2, 0.15, 1e-5);
    CHECK(tc.exec_time_us > 0.0f);
    CHECK_EQ_INT(tc.tick_lo, 12);
    /* a COMMAND while ENABLED updates the force only */
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 0.2f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_NEAR(drv.force_cmd_n, 0.2, 1e-6);
    /* saturation: a large force command (within a raised limit) clips at i_max */
    drv.force_cmd_max_n = 2000.0f;
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 2000.0f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(sensor(13, 123456789, clk.now_ns), FH_OK);
    a = expect_act(13, FRAMES_STATE_ENABLED);
    CHECK_NEAR(a.i_ref_a, 10.0, 1e-6);
    CHECK_EQ_INT(a.saturated, 1);
    drain();
    /* disable */
    CHECK_EQ_INT(command(FRAMES_MODE_DISABLE, false, 0.0f, clk.now_ns), FH_OK);
    expect_status(FRAMES_STATE_IDLE, FRAMES_FAULT_NONE);
    CHECK_EQ_INT(sensor(14, 123456789, clk.now_ns), FH_OK);
    a = expect_act(14, FRAMES_STATE_IDLE);
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
}

static void test_counters(void)
{
    setup(0);
    (void)drive_start(&drv, clk.now_ns);
    CHECK_EQ_INT(sensor(100, 0, clk.now_ns), FH_OK);
    drain();
    /* late: equal and older ticks get no answer */
    CHECK_EQ_INT(sensor(100, 0, clk.now_ns), FH_OK);
    CHECK_EQ_INT(sensor(99, 0, clk.now_ns), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    /* missing: a gap of 3 ticks (idle: no fault) */
    CHECK_EQ_INT(sensor(104, 0, clk.now_ns), FH_OK);
    expect_act(104, FRAMES_STATE_IDLE);
    /* malformed: SENSOR and COMMAND with dlc 7, COMMAND with mode 5 */
    uint8_t data[8] = { 0 };
    CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_SENSOR), data, 7, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_COMMAND), data, 7, clk.now_ns), FH_OK);
    CHECK_EQ_INT(command(5, false, 0.1f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_IDLE);
    struct frames_status_counters c = counters_now();
    CHECK_EQ_INT(c.late, 2);
    CHECK_EQ_INT(c.missing, 3);
    CHECK_EQ_INT(c.malformed, 3);
    /* tick wrap: FRAMES_TICK_MASK -> 0 is the next tick; ticks behind it are late */
    setup(0);
    (void)drive_start(&drv, clk.now_ns);
    CHECK_EQ_INT(sensor(FRAMES_TICK_MASK - 1u, 0, clk.now_ns), FH_OK);
    CHECK_EQ_INT(sensor(FRAMES_TICK_MASK, 0, clk.now_ns), FH_OK);
    drain();
    CHECK_EQ_INT(sensor(0, 0, clk.now_ns), FH_OK);
    expect_act(0, FRAMES_STATE_IDLE);
    drain();
    CHECK_EQ_INT(sensor(FRAMES_TICK_MASK - 15u, 0, clk.now_ns), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_EQ_INT(drv.counters.missing, 0);
    CHECK_EQ_INT(drv.counters.late, 1);
}

static void enable_and_run(uint32_t first_tick, int n)
{
    (void)drive_start(&drv, clk.now_ns);
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 0.1f, clk.now_ns), FH_OK);
    for (int k = 0; k < n; k++) {
        CHECK_EQ_INT(sensor(first_tick + (uint32_t)k, 5000000000LL, clk.now_ns), FH_OK);
    }
    drain();
}

static void test_gap_watchdog_and_clear(void)
{
    setup(0);
    enable_and_run(1, 5);
    /* gap of watchdog_ticks - 1 (19): still enabled */
    CHECK_EQ_INT(sensor(5 + 20, 5000000000LL, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    drain();
    /* gap of 20 = watchdog_ticks: FAULT SENSOR_GAP, i_ref 0, ACTUATION first */
    CHECK_EQ_INT(sensor(25 + 21, 5000000000LL, clk.now_ns), FH_OK);
    struct frames_actuation a = expect_act(46, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
    struct fh_can_frame f;
    while (can_fake_take(&fake, &f) == FH_OK && f.id != id_of(FRAMES_MSG_STATUS)) {
    }
    struct frames_status st;
    CHECK_EQ_INT(frames_unpack_status(&f, NODE, &st), FH_OK);
    CHECK_EQ_INT(st.state, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(st.fault_code, FRAMES_FAULT_SENSOR_GAP);
    drain();
    /* FAULT: SENSOR still answered with 0 */
    CHECK_EQ_INT(sensor(47, 5000000000LL, clk.now_ns), FH_OK);
    a = expect_act(47, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
    drain();
    /* FORCE while FAULT does nothing */
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 0.1f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    /* clear_fault -> IDLE, fault NONE */
    CHECK_EQ_INT(command(FRAMES_MODE_DISABLE, true, 0.0f, clk.now_ns), FH_OK);
    expect_status(FRAMES_STATE_IDLE, FRAMES_FAULT_NONE);
    /* and a fresh enable works, re-latching the position */
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 0.1f, clk.now_ns), FH_OK);
    expect_status(FRAMES_STATE_ENABLED, FRAMES_FAULT_NONE);
    CHECK_EQ_INT(sensor(48, -7000000000LL, clk.now_ns), FH_OK);
    a = expect_act(48, FRAMES_STATE_ENABLED);
    CHECK_NEAR(a.i_ref_a, 0.01, 1e-7);
}

static void test_time_watchdog(void)
{
    setup(5 * MS);
    enable_and_run(1, 3);
    const uint64_t t0 = clk.now_ns;
    CHECK_EQ_INT(drive_poll(&drv, t0 + 4 * MS), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    /* the port is told to wake at the deadline, not later */
    const uint64_t due = drive_poll_due_ns(&drv, t0 + 4 * MS);
    CHECK(due <= 1 * MS && due > 1 * MS - 20000u);   /* t0 is a few clock reads after */
    CHECK_EQ_INT(drive_poll_due_ns(&drv, t0 + 5 * MS) == 0u, 1);
    CHECK_EQ_INT(drive_poll(&drv, t0 + 5 * MS), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    /* zero current at once (no SENSOR to answer), stamped with the last tick; then STATUS */
    struct frames_actuation a = expect_act(3, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
    expect_status(FRAMES_STATE_FAULT, FRAMES_FAULT_SENSOR_TIMEOUT);
    CHECK_EQ_INT(drv.i_ref_a == 0.0f, 1);
    CHECK_EQ_INT(drive_poll(&drv, t0 + 7 * MS), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);   /* once */
    CHECK_EQ_INT(drive_poll_due_ns(&drv, t0 + 7 * MS) == UINT64_MAX, 1);
    /* default timeout = watchdog_ticks * period_s = 20 * 100 us = 2 ms */
    setup(0);
    CHECK_EQ_INT(drv.watchdog_timeout_ns, 2 * MS);
    /* the timeout also runs from the enable when no SENSOR ever comes */
    (void)drive_start(&drv, clk.now_ns);
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 0.1f, clk.now_ns), FH_OK);
    drain();
    CHECK_EQ_INT(drive_poll(&drv, clk.now_ns + 3 * MS), FH_OK);
    expect_act(0, FRAMES_STATE_FAULT);
    expect_status(FRAMES_STATE_FAULT, FRAMES_FAULT_SENSOR_TIMEOUT);
}

static void test_send_failure_counted(void)
{
    setup(0);
    fake.send_result = FH_ERR_FULL;
    CHECK_EQ_INT(drive_start(&drv, clk.now_ns), FH_ERR_FULL);
    CHECK_EQ_INT(drv.counters.send_errors, 2);
    fake.send_result = 0;
    CHECK_EQ_INT(sensor(1, 0, clk.now_ns), FH_OK);
    expect_act(1, FRAMES_STATE_IDLE);
}

/* Last STATUS sent since the previous drain (there is one per state change). */
static struct frames_status last_status(void)
{
    struct frames_status st;
    memset(&st, 0, sizeof st);
    struct fh_can_frame f;
    while (can_fake_take(&fake, &f) == FH_OK) {
        if (f.id == id_of(FRAMES_MSG_STATUS)) {
            CHECK_EQ_INT(frames_unpack_status(&f, NODE, &st), FH_OK);
        }
    }
    return st;
}

static void clear_and_enable(void)
{
    CHECK_EQ_INT(command(FRAMES_MODE_DISABLE, true, 0.0f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_IDLE);
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 0.1f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    drain();
}

static void test_untrusted_sensor_faults(void)
{
    uint8_t data[8] = { 0 };
    /* wrong length: one or two are counted and ignored, the third in a row faults */
    setup(0);
    enable_and_run(1, 5);
    CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_SENSOR), data, 7, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_SENSOR), data, 3, clk.now_ns), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_EQ_INT(sensor(6, 5000000000LL, clk.now_ns), FH_OK);   /* a good one resets the run */
    expect_act(6, FRAMES_STATE_ENABLED);
    drain();
    for (int i = 0; i < (int)DRIVE_SENSOR_BAD_RUN; i++) {
        CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_SENSOR), data, 0, clk.now_ns), FH_OK);
    }
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(drv.i_ref_a == 0.0f, 1);
    CHECK_EQ_INT(last_status().fault_code, FRAMES_FAULT_SENSOR_CORRUPT);
    CHECK_EQ_INT(drv.counters.malformed, 5);
    /* recovery: clear, enable, control again */
    clear_and_enable();
    CHECK_EQ_INT(sensor(7, 5000000000LL, clk.now_ns), FH_OK);
    expect_act(7, FRAMES_STATE_ENABLED);
    drain();

    /* a position jump beyond DRIVE_VEL_PLAUSIBLE_M_PER_S: ignored; a run of them faults */
    const int64_t jump = 100000000LL;   /* 1 mm in one 100 us tick: 10 m/s */
    CHECK_EQ_INT(sensor(8, 5000000000LL + 2 * jump, clk.now_ns), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_EQ_INT(sensor(9, 5000000000LL + jump / 2, clk.now_ns), FH_OK);   /* plausible */
    expect_act(9, FRAMES_STATE_ENABLED);
    drain();
    for (uint32_t k = 10; k < 10 + DRIVE_SENSOR_BAD_RUN; k++) {
        CHECK_EQ_INT(sensor(k, -5000000000LL, clk.now_ns), FH_OK);
    }
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(last_status().fault_code, FRAMES_FAULT_SENSOR_IMPLAUSIBLE);
    /* in FAULT the new position is taken as it is (no loop to protect) */
    CHECK_EQ_INT(sensor(20, -5000000000LL, clk.now_ns), FH_OK);
    expect_act(20, FRAMES_STATE_FAULT);
    clear_and_enable();
    CHECK_EQ_INT(sensor(21, -5000000000LL, clk.now_ns), FH_OK);
    expect_act(21, FRAMES_STATE_ENABLED);
    drain();

    /* a corrupted tick far ahead: later frames look late; the run resyncs and faults */
    CHECK_EQ_INT(sensor(21 + FRAMES_TICK_HALF / 2u, -5000000000LL, clk.now_ns), FH_OK);
    CHECK_EQ_INT(last_status().fault_code, FRAMES_FAULT_SENSOR_GAP);
    clear_and_enable();
    uint32_t k = 22;
    for (; k < 22 + DRIVE_LATE_RESYNC_RUN - 1u; k++) {
        CHECK_EQ_INT(sensor(k, -5000000000LL, clk.now_ns), FH_OK);
    }
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    CHECK_EQ_INT(sensor(k, -5000000000LL, clk.now_ns), FH_OK);
    expect_act(k, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(last_status().fault_code, FRAMES_FAULT_SENSOR_SEQUENCE);
    CHECK_EQ_INT(sensor(k + 1, -5000000000LL, clk.now_ns), FH_OK);
    expect_act(k + 1, FRAMES_STATE_FAULT);
    drain();
}

static void test_flood_fault(void)
{
    setup(0);
    enable_and_run(1, 3);
    uint8_t junk[8];
    memset(junk, 0xff, sizeof junk);   /* mode 15: a malformed COMMAND */
    for (unsigned i = 0; i < DRIVE_FLOOD_FRAMES; i++) {
        CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_COMMAND), junk, 8, clk.now_ns), FH_OK);
    }
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_COMMAND), junk, 8, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(last_status().fault_code, FRAMES_FAULT_BUS_FLOOD);
    /* a SENSOR resets the count: the same number with SENSORs between is fine */
    clear_and_enable();
    for (unsigned i = 0; i < 2u * DRIVE_FLOOD_FRAMES; i++) {
        CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_COMMAND), junk, 8, clk.now_ns), FH_OK);
        if (i % 32u == 0u) {
            CHECK_EQ_INT(sensor(4 + i / 32u, 5000000000LL, clk.now_ns), FH_OK);
        }
    }
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    drain();
}

/* Frames sent since the last drain: ACTUATIONs with state ENABLED, and the last state. */
static int enabled_actuations(uint8_t *last_state, bool *zero_stop)
{
    int n = 0;
    struct fh_can_frame f;
    while (can_fake_take(&fake, &f) == FH_OK) {
        if (f.id != id_of(FRAMES_MSG_ACTUATION)) {
            continue;
        }
        struct frames_actuation a;
        CHECK_EQ_INT(frames_unpack_actuation(&f, NODE, &a), FH_OK);
        *last_state = a.state;
        if (a.state == FRAMES_STATE_ENABLED) {
            n++;
        } else if (a.state == FRAMES_STATE_FAULT && a.i_ref_a == 0.0f) {
            *zero_stop = true;
        }
    }
    return n;
}

/* A second node writing SENSOR frames at any offset from the plant's: FAULT with zero
 * current, and the drive acts on at most DRIVE_REORDER_TICKS + 1 of its frames. */
static void test_second_sensor_stream(void)
{
    static const int offsets[] = { -5000, -40, -31, -10, -1, 0, 1, 2, 4, 5, 6, 10, 19, 25, 5000 };
    const int64_t pos = 5000000000LL, spoof = pos + 50000000LL;   /* +0.5 mm */
    for (unsigned c = 0; c < sizeof offsets / sizeof offsets[0]; c++) {
        setup(0);
        enable_and_run(10000, 40);   /* ticks 10000..10039 */
        uint8_t state = FRAMES_STATE_ENABLED;
        bool stop = false;
        int acted = 0;
        int steps = 0;
        for (uint32_t k = 10040; steps < 40 && drv.state == FRAMES_STATE_ENABLED; k++, steps++) {
            CHECK_EQ_INT(sensor(k, pos, clk.now_ns), FH_OK);
            (void)enabled_actuations(&state, &stop);
            if (drv.state != FRAMES_STATE_ENABLED) {
                break;
            }
            CHECK_EQ_INT(sensor((uint32_t)((int64_t)k + offsets[c]) & FRAMES_TICK_MASK, spoof,
                                clk.now_ns), FH_OK);
            acted += enabled_actuations(&state, &stop);
        }
        CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
        CHECK(drv.fault == FRAMES_FAULT_SENSOR_CONFLICT || drv.fault == FRAMES_FAULT_SENSOR_GAP);
        CHECK(acted <= (int)DRIVE_REORDER_TICKS + 1);
        CHECK(steps <= (int)DRIVE_REORDER_TICKS + 1);
        CHECK_EQ_INT(state, FRAMES_STATE_FAULT);
        CHECK_EQ_INT(drv.i_ref_a == 0.0f, 1);
        CHECK(stop || drv.fault == FRAMES_FAULT_SENSOR_GAP);   /* a GAP answers with FAULT 0 */
    }
}

/* One stream through a degraded link: copies, reordered pairs, frames two ticks late,
 * drops: counted, never a fault. */
static void test_one_stream_degraded(void)
{
    setup(0);
    enable_and_run(1, 5);
    const int64_t pos = 5000000000LL;
    for (uint32_t k = 6; k < 400; k++) {
        const int64_t p = pos + (int64_t)k * 1000;
        if (k % 7u == 0u) {
            continue;   /* dropped */
        }
        if (k % 11u == 0u) {   /* reordered: k+1 first */
            CHECK_EQ_INT(sensor(k + 1u, p + 1000, clk.now_ns), FH_OK);
            CHECK_EQ_INT(sensor(k, p, clk.now_ns), FH_OK);
            k++;
            continue;
        }
        if (k % 13u == 0u) {   /* two ticks late */
            CHECK_EQ_INT(sensor(k + 1u, p + 1000, clk.now_ns), FH_OK);
            CHECK_EQ_INT(sensor(k + 2u, p + 2000, clk.now_ns), FH_OK);
            CHECK_EQ_INT(sensor(k, p, clk.now_ns), FH_OK);
            k += 2u;
            continue;
        }
        CHECK_EQ_INT(sensor(k, p, clk.now_ns), FH_OK);
        if (k % 3u == 0u) {
            CHECK_EQ_INT(sensor(k, p, clk.now_ns), FH_OK);   /* a copy */
        }
        drain();
    }
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    CHECK(drv.counters.late > 100u);
    /* the same tick again with another position is a second writer, even once */
    CHECK_EQ_INT(sensor(398, pos, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(drv.fault, FRAMES_FAULT_SENSOR_CONFLICT);
    struct frames_actuation a = expect_act(drv.last_tick, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
}

/* A force command beyond force_cmd_max_n is refused: COMMAND_INVALID, zero at once. */
static void test_force_limit(void)
{
    setup(0);
    CHECK_NEAR(drv.force_cmd_max_n, 10.0, 1e-6);   /* params.toml's default */
    (void)drive_start(&drv, clk.now_ns);
    drain();
    /* from IDLE: not enabled, FAULT */
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 10.5f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(last_status().fault_code, FRAMES_FAULT_COMMAND_INVALID);
    clear_and_enable();
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, -10.0f, clk.now_ns), FH_OK);   /* at it */
    CHECK_EQ_INT(sensor(1, 0, clk.now_ns), FH_OK);
    expect_act(1, FRAMES_STATE_ENABLED);
    drain();
    /* while ENABLED: the raw int32 extremes of the wire */
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, -2147.0f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    struct frames_actuation a = expect_act(1, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
    expect_status(FRAMES_STATE_FAULT, FRAMES_FAULT_COMMAND_INVALID);
    CHECK_NEAR(drv.force_cmd_n, -10.0, 1e-6);   /* the refused force never took effect */
    CHECK_EQ_INT(sensor(2, 0, clk.now_ns), FH_OK);
    a = expect_act(2, FRAMES_STATE_FAULT);
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
    /* DISABLE carries no force to check */
    clear_and_enable();
    CHECK_EQ_INT(command(FRAMES_MODE_DISABLE, false, 2147.0f, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_IDLE);
}

/* A SENSOR frame as the plant packed it, then bit `bit` of its data flipped. */
static int sensor_flipped(uint32_t tick, int64_t pos_raw, unsigned bit, uint64_t now)
{
    struct fh_can_frame f;
    const struct frames_sensor s = { .tick = tick, .pos_raw = pos_raw };
    CHECK_EQ_INT(frames_pack_sensor(&f, NODE, &s), FH_OK);
    f.data[bit / 8u] ^= (uint8_t)(1u << (bit % 8u));
    return drive_on_frame(&drv, f.id, f.data, f.dlc, now);
}

static void test_e2e_sensor(void)
{
    /* the lowest position bit (16: SENSOR.pos_m starts there) is 10 pm: far inside the
     * plausible step, so only the CRC can tell. Counted, never acted on, no fault. */
    setup(0);
    enable_and_run(1, 5);
    const struct drive_counters c0 = drv.counters;
    CHECK_EQ_INT(sensor_flipped(6, 5000000000LL, 16u, clk.now_ns), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    CHECK_EQ_INT(drv.pos_raw_last, 5000000000LL);
    CHECK_EQ_INT(sensor(6, 5000000000LL, clk.now_ns), FH_OK);   /* the good one is taken */
    expect_act(6, FRAMES_STATE_ENABLED);
    drain();
    CHECK_EQ_INT(drv.counters.malformed, c0.malformed + 1u);
    CHECK_EQ_INT(drv.counters.late, c0.late);
    /* a second writer with bad CRCs between the plant's frames: never a fault */
    for (uint32_t k = 7; k < 7 + 3u * DRIVE_SENSOR_BAD_RUN; k++) {
        CHECK_EQ_INT(sensor_flipped(k, 5000000000LL + 7, 60u, clk.now_ns), FH_OK);
        CHECK_EQ_INT(sensor(k, 5000000000LL, clk.now_ns), FH_OK);
        expect_act(k, FRAMES_STATE_ENABLED);
        drain();
    }
    /* a run of them (the link corrupts every frame): SENSOR_CRC, zero current at once */
    const uint32_t k = 7 + 3u * DRIVE_SENSOR_BAD_RUN;
    for (uint32_t i = 0; i < DRIVE_SENSOR_BAD_RUN; i++) {
        CHECK_EQ_INT(sensor_flipped(k + i, 5000000000LL, 16u + i, clk.now_ns), FH_OK);
    }
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);
    struct frames_actuation a = expect_act(k - 1u, FRAMES_STATE_FAULT);   /* the stop */
    CHECK_EQ_INT(a.i_ref_a == 0.0f, 1);
    CHECK_EQ_INT(last_status().fault_code, FRAMES_FAULT_SENSOR_CRC);
    /* a good frame moved to another node's identifier fails too (the id is in the CRC) */
    setup(0);
    enable_and_run(1, 5);
    struct fh_can_frame f;
    const struct frames_sensor s = { .tick = 6, .pos_raw = 5000000000LL };
    CHECK_EQ_INT(frames_pack_sensor(&f, NODE + 1u, &s), FH_OK);
    CHECK_EQ_INT(drive_on_frame(&drv, id_of(FRAMES_MSG_SENSOR), f.data, f.dlc, clk.now_ns), FH_OK);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_EQ_INT(drv.counters.malformed, 1);
}

static void test_e2e_command(void)
{
    setup(0);
    enable_and_run(1, 5);   /* the FORCE command took seq 1 */
    /* a bad CRC: counted malformed, ignored (the force stays), no fault */
    struct fh_can_frame f;
    const struct frames_command bad = { .mode = FRAMES_MODE_FORCE, .seq = 2, .force_cmd_n = 0.5f };
    CHECK_EQ_INT(frames_pack_command(&f, NODE, &bad), FH_OK);
    f.data[2] ^= 0x01u;
    CHECK_EQ_INT(drive_on_frame(&drv, f.id, f.data, f.dlc, clk.now_ns), FH_OK);
    CHECK_NEAR(drv.force_cmd_n, 0.1, 1e-6);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    CHECK_EQ_INT(drv.counters.malformed, 1);
    /* ahead by 1..127: taken */
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.2f, 2, clk.now_ns), FH_OK);
    CHECK_NEAR(drv.force_cmd_n, 0.2, 1e-6);
    /* a copy (same seq) and a stale one (a replay of seq 1): counted late, ignored */
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.3f, 2, clk.now_ns), FH_OK);
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.3f, 1, clk.now_ns), FH_OK);
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.3f,
                             (uint8_t)(2u + E2E_COMMAND_COUNTER_MAX_DELTA + 1u), clk.now_ns), FH_OK);
    CHECK_NEAR(drv.force_cmd_n, 0.2, 1e-6);
    CHECK_EQ_INT(drv.counters.late, 3);
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.3f,
                             (uint8_t)(2u + E2E_COMMAND_COUNTER_MAX_DELTA), clk.now_ns), FH_OK);
    CHECK_NEAR(drv.force_cmd_n, 0.3, 1e-6);
    /* the sequence wraps: 255 -> 0 is one ahead */
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.1f, 255, clk.now_ns), FH_OK);
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.15f, 0, clk.now_ns), FH_OK);
    CHECK_NEAR(drv.force_cmd_n, 0.15, 1e-6);
    drain();
    /* a host that restarted (its seq from 1 again, here stale): DISABLE, which can only stop
     * the drive, is taken and restarts the sequence; its next FORCE enables again */
    CHECK_EQ_INT(command_seq(FRAMES_MODE_DISABLE, true, 0.0f, 1, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_IDLE);
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.1f, 1, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_IDLE);   /* a copy of seq 1: refused */
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 0.1f, 2, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    /* in FAULT every command is taken (it can at most clear to IDLE) */
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, false, 50.0f, 3, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_FAULT);   /* COMMAND_INVALID */
    CHECK_EQ_INT(command_seq(FRAMES_MODE_FORCE, true, 0.1f, 3, clk.now_ns), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_IDLE);
}

/* The next run of a harness restarts its ticks at 0: after a silence of a watchdog period
 * with no current flowing, that is a new stream, answered and enabled as the first was.
 * Within the period, the same frames are late ones of the old stream. */
static void test_new_stream_after_silence(void)
{
    setup(5 * MS);
    (void)drive_start(&drv, clk.now_ns);
    drain();
    for (uint32_t k = 0; k < 50; k++) {
        CHECK_EQ_INT(sensor(k, 1000 + k, clk.now_ns), FH_OK);
    }
    drain();
    const uint32_t late0 = drv.counters.late;
    CHECK_EQ_INT(sensor(0, 1000, clk.now_ns + 1 * MS), FH_OK);   /* too soon: late */
    CHECK_EQ_INT(drv.counters.late, late0 + 1);
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    const uint64_t later = clk.now_ns + 6 * MS;   /* past the watchdog period */
    CHECK_EQ_INT(sensor(0, 5000, later), FH_OK);
    expect_act(0, FRAMES_STATE_IDLE);
    CHECK_EQ_INT(drv.counters.late, late0 + 1);
    drain();
    CHECK_EQ_INT(command(FRAMES_MODE_FORCE, false, 0.1f, later), FH_OK);
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    drain();
    for (uint32_t k = 1; k < 5; k++) {   /* the tick of the old stream's history: no conflict */
        CHECK_EQ_INT(sensor(k, 5000, later), FH_OK);
        expect_act(k, FRAMES_STATE_ENABLED);
        drain();
    }
    CHECK_EQ_INT(drv.state, FRAMES_STATE_ENABLED);
    /* at once, when the host says so: disable with clear_fault while no current flows */
    CHECK_EQ_INT(command(FRAMES_MODE_DISABLE, false, 0.0f, later), FH_OK);
    drain();
    CHECK_EQ_INT(sensor(0, 9000, later), FH_OK);   /* an old tick, no new session: late */
    CHECK_EQ_INT(can_fake_pending(&fake), 0);
    CHECK_EQ_INT(command(FRAMES_MODE_DISABLE, true, 0.0f, later), FH_OK);
    CHECK_EQ_INT(sensor(0, 9000, later), FH_OK);
    expect_act(0, FRAMES_STATE_IDLE);
}

int main(void)
{
    test_boot_idle_status();
    test_idle_sensor_and_enable();
    test_counters();
    test_gap_watchdog_and_clear();
    test_time_watchdog();
    test_send_failure_counted();
    test_untrusted_sensor_faults();
    test_flood_fault();
    test_second_sensor_stream();
    test_one_stream_degraded();
    test_force_limit();
    test_e2e_sensor();
    test_e2e_command();
    test_new_stream_after_silence();
    return fh_test_done("test_drive");
}
