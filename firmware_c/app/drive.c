#include "drive.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "core_params.h"
#include "fh_err.h"
#include "forcehil_can.h"


void drive_core_config(const struct param_set *ps, struct core_config *out)
{
    core_config_from_params(ps->values, out);
}

static int64_t pos_step_max_raw(float period_s)
{
    /* one count of SENSOR.pos_m, from the DBC's scale via the generated codec */
    const double count_m = (double)forcehil_can_sensor_pos_m_decode(1);
    return (int64_t)(DRIVE_VEL_PLAUSIBLE_M_PER_S * (double)period_s / count_m);
}

int drive_init(struct drive *d, const struct drive_config *cfg, const struct hal_can *can,
               const struct hal_clock *clock)
{
    if (d == NULL || cfg == NULL || can == NULL || clock == NULL || can->ops == NULL ||
        can->ops->send == NULL || clock->ops == NULL || clock->ops->now_ns == NULL) {
        return FH_ERR_INVAL;
    }
    if (cfg->node_id < FRAMES_NODE_MIN || cfg->node_id > FRAMES_NODE_MAX) {
        return FH_ERR_RANGE;
    }
    memset(d, 0, sizeof *d);
    d->can = *can;
    d->clock = *clock;
    d->node_id = cfg->node_id;
    d->fw_major = cfg->fw_major;
    d->fw_minor = cfg->fw_minor;
    d->fw_patch = cfg->fw_patch;
    drive_core_config(&cfg->params, &d->core_cfg);
    const int err = core_init(&d->core, &d->core_cfg);
    if (err != FH_OK) {
        return err;
    }
    const float *v = cfg->params.values;
    d->watchdog_ticks = (uint32_t)v[PARAM_WATCHDOG_TICKS];
    d->telemetry_decimation = (uint32_t)v[PARAM_TELEMETRY_DECIMATION];
    d->status_decimation = (uint32_t)v[PARAM_STATUS_DECIMATION];
    if (d->watchdog_ticks == 0u || d->telemetry_decimation == 0u || d->status_decimation == 0u) {
        return FH_ERR_RANGE;
    }
    d->params = cfg->params;
    d->cfg_watchdog_timeout_ns = cfg->watchdog_timeout_ns;
    d->watchdog_timeout_ns = cfg->watchdog_timeout_ns;
    if (d->watchdog_timeout_ns == 0u) {
        d->watchdog_timeout_ns =
            (uint64_t)((double)d->watchdog_ticks * (double)v[PARAM_PERIOD_S] * 1e9 + 0.5);
    }
    d->pos_step_max_raw = pos_step_max_raw(v[PARAM_PERIOD_S]);
    d->force_cmd_max_n = v[PARAM_FORCE_CMD_MAX_N];
    d->state = FRAMES_STATE_BOOT;
    d->fault = FRAMES_FAULT_NONE;
    return FH_OK;
}

/* A clock that steps back (tests, or a port bug) must not look like a huge timeout. */
static uint64_t elapsed_ns(uint64_t now_ns, uint64_t then_ns)
{
    return now_ns > then_ns ? now_ns - then_ns : 0u;
}

static void count(uint32_t *c)
{
    if (*c < FRAMES_COUNTER_MAX) {
        (*c)++;
    }
}

/* Keep the first error but try every frame: one refused frame must not hide the rest. */
static void send(struct drive *d, const struct fh_can_frame *f, int *first_err)
{
    const int err = hal_can_send(&d->can, f);
    if (err != FH_OK) {
        d->counters.send_errors++;
        if (*first_err == FH_OK) {
            *first_err = err;
        }
    }
}

static void send_status(struct drive *d, uint64_t now_ns, int *first_err)
{
    struct fh_can_frame f;
    const struct frames_status st = {
        .state = (uint8_t)d->state,
        .fault_code = (uint8_t)d->fault,
        .fw_major = d->fw_major,
        .fw_minor = d->fw_minor,
        .fw_patch = d->fw_patch,
        .heartbeat = d->heartbeat,
        .tick_lo = (uint16_t)(d->last_tick & 0xffffu),
    };
    d->heartbeat++;
    if (frames_pack_status(&f, d->node_id, &st) == FH_OK) {
        send(d, &f, first_err);
    }
    const struct frames_status_counters sc = {
        .late = d->counters.late,
        .missing = d->counters.missing,
        .malformed = d->counters.malformed,
    };
    if (frames_pack_status_counters(&f, d->node_id, &sc) == FH_OK) {
        send(d, &f, first_err);
    }
    d->last_status_ns = now_ns;
    d->status_pending = false;
}

static void set_state(struct drive *d, enum frames_state s)
{
    if (d->state != s) {
        d->state = s;
        d->status_pending = true;
    }
}

static void enter_fault(struct drive *d, enum frames_fault code)
{
    d->fault = code;
    d->i_ref_a = 0.0f;
    d->saturated = false;
    if (d->state != FRAMES_STATE_FAULT) {
        d->stop_pending = true;
    }
    set_state(d, FRAMES_STATE_FAULT);
}

/* The amplifier holds the last current it was sent: a fault with no SENSOR to answer
 * still commands zero at once, stamped with the last accepted tick. */
static void send_stop(struct drive *d, int *first_err)
{
    d->stop_pending = false;
    struct fh_can_frame f;
    const struct frames_actuation a = {
        .tick = d->last_tick, .i_ref_a = 0.0f, .saturated = false, .state = (uint8_t)d->state,
    };
    if (frames_pack_actuation(&f, d->node_id, &a) == FH_OK) {
        send(d, &f, first_err);
    }
}

int drive_start(struct drive *d, uint64_t now_ns)
{
    if (d == NULL) {
        return FH_ERR_INVAL;
    }
    if (d->state != FRAMES_STATE_BOOT) {
        return FH_ERR_STATE;
    }
    set_state(d, FRAMES_STATE_IDLE);
    int err = FH_OK;
    send_status(d, now_ns, &err);
    return err;
}

/* No current flows: the SENSOR stream that comes next is a new one (its ticks, and the
 * history against which a second stream is recognised, start anew). */
static void forget_stream(struct drive *d)
{
    d->have_tick = false;
    d->hist_len = 0u;
    d->hist_next = 0u;
}

static void on_command(struct drive *d, const struct fh_can_frame *f, uint64_t now_ns)
{
    struct frames_command c;
    if (frames_unpack_command(f, d->node_id, &c) != FH_OK ||
        (c.mode != FRAMES_MODE_DISABLE && c.mode != FRAMES_MODE_FORCE)) {
        count(&d->counters.malformed);
        return;
    }
    const bool can_act = c.mode == FRAMES_MODE_FORCE && d->state != FRAMES_STATE_FAULT;
    const uint32_t ahead = ((uint32_t)c.seq - d->last_seq) & FRAMES_SEQ_MASK;
    if (can_act && d->have_seq && (ahead == 0u || ahead > E2E_COMMAND_COUNTER_MAX_DELTA)) {
        count(&d->counters.late);   /* a copy, or stale: the newer command stands */
        return;
    }
    d->have_seq = true;
    d->last_seq = c.seq;
    if (c.mode == FRAMES_MODE_DISABLE && c.clear_fault && d->state == FRAMES_STATE_IDLE) {
        forget_stream(d);   /* a host starting a session: its SENSOR ticks start anew */
    }
    if (d->state == FRAMES_STATE_FAULT) {
        /* Clearing only returns to IDLE: enabling needs a FORCE command of its own. */
        if (c.clear_fault) {
            d->fault = FRAMES_FAULT_NONE;
            set_state(d, FRAMES_STATE_IDLE);
        }
        return;
    }
    if (c.mode == FRAMES_MODE_DISABLE) {
        if (d->state == FRAMES_STATE_ENABLED) {
            d->i_ref_a = 0.0f;
            d->saturated = false;
            set_state(d, FRAMES_STATE_IDLE);
        }
        return;
    }
    if (!(fabsf(c.force_cmd_n) <= d->force_cmd_max_n)) {
        enter_fault(d, FRAMES_FAULT_COMMAND_INVALID);   /* refused: the last force stays */
        return;
    }
    d->force_cmd_n = c.force_cmd_n;
    if (d->state == FRAMES_STATE_IDLE) {
        core_reset(&d->core);
        d->latch_pending = true;
        d->last_sensor_ns = now_ns;   /* the timeout runs from the enable */
        d->frames_since_sensor = 0;   /* and so does the flood count */
        set_state(d, FRAMES_STATE_ENABLED);
    }
}

/* Control for one accepted tick; returns the current to send. */
static float control(struct drive *d, int64_t pos_raw, float *exec_time_us)
{
    if (d->latch_pending) {
        d->pos_raw_ref = pos_raw;
        d->latch_pending = false;
    }
    uint64_t t0 = 0, t1 = 0;
    (void)hal_clock_now_ns(&d->clock, &t0);
    const float x_m = frames_pos_delta_m(pos_raw, d->pos_raw_ref);
    float i = core_step(&d->core, x_m, d->force_cmd_n);
    (void)hal_clock_now_ns(&d->clock, &t1);
    *exec_time_us = (float)elapsed_ns(t1, t0) * 1e-3f;
    if (!isfinite(i) || !isfinite(d->core.rfob.force_hat_n) || !isfinite(d->core.dob.dist_hat_n)) {
        enter_fault(d, FRAMES_FAULT_NUMERIC);
        return 0.0f;
    }
    d->saturated = d->core.fc.saturated;
    return i;
}

/* An untrusted SENSOR: counted and ignored; a run of them while ENABLED faults. */
static void untrusted_sensor(struct drive *d, enum frames_fault code)
{
    count(&d->counters.malformed);
    d->bad_run++;
    if (d->state == FRAMES_STATE_ENABLED && d->bad_run >= DRIVE_SENSOR_BAD_RUN) {
        enter_fault(d, code);
    }
}

static uint64_t abs_diff_u64(int64_t a, int64_t b)
{
    return a > b ? (uint64_t)a - (uint64_t)b : (uint64_t)b - (uint64_t)a;
}

static void remember_sensor(struct drive *d, uint32_t tick, int64_t pos_raw)
{
    d->hist_tick[d->hist_next] = tick;
    d->hist_pos[d->hist_next] = pos_raw;
    d->hist_next = (d->hist_next + 1u) % DRIVE_SENSOR_HISTORY;
    if (d->hist_len < DRIVE_SENSOR_HISTORY) {
        d->hist_len++;
    }
}

enum late_kind { LATE_COPY, LATE_REORDERED, LATE_CONFLICT, LATE_UNEXPLAINED };

/* What a late SENSOR (tick at or behind the last accepted one) says about the stream. */
static enum late_kind classify_late(const struct drive *d, const struct frames_sensor *s)
{
    for (uint32_t i = 0; i < d->hist_len; i++) {
        if (d->hist_tick[i] == s->tick) {
            return d->hist_pos[i] == s->pos_raw ? LATE_COPY : LATE_CONFLICT;
        }
    }
    const uint32_t back = (d->last_tick - s->tick) & FRAMES_TICK_MASK;
    return back > 0u && back <= DRIVE_REORDER_TICKS ? LATE_REORDERED : LATE_UNEXPLAINED;
}

/* A late SENSOR is never acted on; it only tells whether a second writer is on the bus. */
static void late_sensor(struct drive *d, const struct frames_sensor *s)
{
    const bool interleaved = d->late_run == 0u;   /* the frame before it was accepted */
    switch (classify_late(d, s)) {
    case LATE_COPY:
        return;
    case LATE_REORDERED:
        remember_sensor(d, s->tick, s->pos_raw);   /* a second copy with other data conflicts */
        return;
    case LATE_CONFLICT:
        if (d->state == FRAMES_STATE_ENABLED) {
            enter_fault(d, FRAMES_FAULT_SENSOR_CONFLICT);
        }
        return;
    case LATE_UNEXPLAINED:
        /* A run of late frames with none accepted between them is one stream that moved
         * (resync below); interleaved with accepted ones, it is two streams. */
        if (!interleaved) {
            return;
        }
        if (d->conflict_window == 0u) {
            d->conflict_count = 0u;
        }
        d->conflict_count++;
        d->conflict_window = DRIVE_SENSOR_HISTORY;
        if (d->state == FRAMES_STATE_ENABLED && d->conflict_count >= DRIVE_CONFLICT_RUN) {
            enter_fault(d, FRAMES_FAULT_SENSOR_CONFLICT);
        }
        return;
    }
}

static void on_sensor(struct drive *d, const struct fh_can_frame *f, uint64_t now_ns, int *err)
{
    struct frames_sensor s;
    const int uerr = frames_unpack_sensor(f, d->node_id, &s);
    if (uerr != FH_OK) {
        untrusted_sensor(d, uerr == FH_ERR_CRC ? FRAMES_FAULT_SENSOR_CRC
                                               : FRAMES_FAULT_SENSOR_CORRUPT);
        return;
    }
    uint32_t gap = 0;
    bool resync = false;
    if (d->have_tick && d->state != FRAMES_STATE_ENABLED &&
        elapsed_ns(now_ns, d->last_sensor_ns) >= d->watchdog_timeout_ns) {
        /* A stream that starts after the last one fell silent for a watchdog period, while
         * no current flows: a new session (the next run of a harness), not late frames of
         * the old one. Enabled, silence is a fault instead (the watchdog). */
        forget_stream(d);
    }
    if (d->have_tick) {
        const uint32_t diff = (s.tick - d->last_tick) & FRAMES_TICK_MASK;
        if (diff == 0u || diff >= FRAMES_TICK_HALF) {
            count(&d->counters.late);
            late_sensor(d, &s);
            /* A corrupted tick far ahead would make every later frame look late and
             * lock the drive out; a long run of "late" frames means the sequence moved. */
            if (++d->late_run < DRIVE_LATE_RESYNC_RUN) {
                return;
            }
            resync = true;
        } else {
            gap = diff - 1u;
        }
    }
    if (!resync && gap < d->watchdog_ticks && d->state == FRAMES_STATE_ENABLED &&
        !d->latch_pending &&
        abs_diff_u64(s.pos_raw, d->pos_raw_last) > (uint64_t)d->pos_step_max_raw * (gap + 1u)) {
        untrusted_sensor(d, FRAMES_FAULT_SENSOR_IMPLAUSIBLE);
        return;
    }
    d->bad_run = 0;
    d->late_run = 0;
    d->frames_since_sensor = 0;
    d->pos_raw_last = s.pos_raw;
    if (resync && d->state == FRAMES_STATE_ENABLED) {
        enter_fault(d, FRAMES_FAULT_SENSOR_SEQUENCE);
    }
    d->have_tick = true;
    d->last_tick = s.tick;
    d->last_sensor_ns = now_ns;
    remember_sensor(d, s.tick, s.pos_raw);
    if (d->conflict_window > 0u) {
        d->conflict_window--;
    }
    if (gap > 0u) {
        const uint32_t room = FRAMES_COUNTER_MAX - d->counters.missing;
        d->counters.missing += gap < room ? gap : room;
        if (d->state == FRAMES_STATE_ENABLED && gap >= d->watchdog_ticks) {
            enter_fault(d, FRAMES_FAULT_SENSOR_GAP);
        }
    }

    float exec_time_us = 0.0f;
    float i = 0.0f;
    d->saturated = false;
    if (d->state == FRAMES_STATE_ENABLED) {
        i = control(d, s.pos_raw, &exec_time_us);
    }
    d->i_ref_a = i;

    struct fh_can_frame out;
    const struct frames_actuation a = {
        .tick = s.tick, .i_ref_a = i, .saturated = d->saturated, .state = (uint8_t)d->state,
    };
    if (frames_pack_actuation(&out, d->node_id, &a) == FH_OK) {
        send(d, &out, err);
    }
    d->stop_pending = false;

    const uint16_t tick_lo = (uint16_t)(s.tick & 0xffffu);
    if (d->telemetry_count == 0u) {
        const bool on = d->state == FRAMES_STATE_ENABLED;
        const struct frames_telemetry_force tf = {
            .tick_lo = tick_lo,
            .force_hat_n = on ? d->core.rfob.force_hat_n : 0.0f,
            .dist_hat_n = on ? d->core.dob.dist_hat_n : 0.0f,
        };
        if (frames_pack_telemetry_force(&out, d->node_id, &tf) == FH_OK) {
            send(d, &out, err);
        }
        const struct frames_telemetry_ctrl tc = {
            .tick_lo = tick_lo,
            .acc_ref_m_per_s2 = on ? d->core.fc.acc_ref_m_per_s2 : 0.0f,
            .exec_time_us = exec_time_us,
        };
        if (frames_pack_telemetry_ctrl(&out, d->node_id, &tc) == FH_OK) {
            send(d, &out, err);
        }
    }
    d->telemetry_count = (d->telemetry_count + 1u) % d->telemetry_decimation;

    if (d->status_count == 0u) {
        d->status_pending = true;
    }
    d->status_count = (d->status_count + 1u) % d->status_decimation;
}

int drive_on_frame(struct drive *d, uint32_t id, const uint8_t *data, uint8_t dlc,
                   uint64_t now_ns)
{
    if (d == NULL || (data == NULL && dlc > 0u)) {
        return FH_ERR_INVAL;
    }
    if (d->uds != NULL && id == FORCEHIL_CAN_UDS_REQUEST_FRAME_ID - 1u + d->node_id) {
        struct fh_can_frame uf = { .id = id, .dlc = dlc > FH_CAN_MAX_DLC ? FH_CAN_MAX_DLC : dlc };
        if (uf.dlc > 0u) {
            memcpy(uf.data, data, uf.dlc);
        }
        return uds_server_on_frame(d->uds, &uf, now_ns);
    }
    if (d->uds != NULL && id == UDS_FUNCTIONAL_REQUEST) {
        struct fh_can_frame uf = { .id = id, .dlc = dlc > FH_CAN_MAX_DLC ? FH_CAN_MAX_DLC : dlc };
        if (uf.dlc > 0u) {
            memcpy(uf.data, data, uf.dlc);
        }
        return uds_server_on_functional(d->uds, &uf, now_ns);
    }
    enum frames_msg msg;
    if (frames_classify(id, d->node_id, &msg) != FH_OK ||
        (msg != FRAMES_MSG_COMMAND && msg != FRAMES_MSG_SENSOR)) {
        return FH_OK;
    }
    /* Only own-id frames pass the acceptance filter: this many of them without a usable
     * SENSOR is a node babbling on our identifiers. */
    if (d->frames_since_sensor < UINT32_MAX) {
        d->frames_since_sensor++;
    }
    if (d->state == FRAMES_STATE_ENABLED && d->frames_since_sensor > DRIVE_FLOOD_FRAMES) {
        enter_fault(d, FRAMES_FAULT_BUS_FLOOD);
    }
    struct fh_can_frame f = { .id = id, .dlc = dlc };
    if (dlc > FH_CAN_MAX_DLC) {
        count(&d->counters.malformed);
        return FH_OK;
    }
    if (dlc > 0u) {
        memcpy(f.data, data, dlc);
    }
    int err = FH_OK;
    if (msg == FRAMES_MSG_SENSOR) {
        on_sensor(d, &f, now_ns, &err);
    } else {
        on_command(d, &f, now_ns);
    }
    if (d->stop_pending) {
        send_stop(d, &err);
    }
    if (d->status_pending) {
        send_status(d, now_ns, &err);
    }
    return err;
}

int drive_poll(struct drive *d, uint64_t now_ns)
{
    if (d == NULL) {
        return FH_ERR_INVAL;
    }
    int err = d->uds != NULL ? uds_server_poll(d->uds, now_ns) : FH_OK;
    if (d->state == FRAMES_STATE_ENABLED && elapsed_ns(now_ns, d->last_sensor_ns) >= d->watchdog_timeout_ns) {
        enter_fault(d, FRAMES_FAULT_SENSOR_TIMEOUT);
    }
    if (d->stop_pending) {
        send_stop(d, &err);
    }
    const bool quiet = !d->have_tick || elapsed_ns(now_ns, d->last_sensor_ns) >= DRIVE_STATUS_PERIOD_NS;
    if (d->state != FRAMES_STATE_BOOT &&
        (d->status_pending || (quiet && elapsed_ns(now_ns, d->last_status_ns) >= DRIVE_STATUS_PERIOD_NS))) {
        send_status(d, now_ns, &err);
    }
    return err;
}

uint64_t drive_poll_due_ns(const struct drive *d, uint64_t now_ns)
{
    uint64_t due = UINT64_MAX;
    if (d->state == FRAMES_STATE_ENABLED) {
        const uint64_t since = elapsed_ns(now_ns, d->last_sensor_ns);
        due = since >= d->watchdog_timeout_ns ? 0u : d->watchdog_timeout_ns - since;
    }
    if (d->status_pending || d->stop_pending) {
        due = 0u;
    }
    return due;
}

void drive_attach_uds(struct drive *d, struct uds_server *uds)
{
    if (d != NULL) {
        d->uds = uds;
    }
}

static int param_by_did(uint16_t did)
{
    for (unsigned i = 0; i < PARAM_COUNT; i++) {
        if (param_table[i].did == did) {
            return (int)i;
        }
    }
    return -1;
}

uint8_t drive_uds_read_did(struct drive *d, uint16_t did, uint8_t *out, uint16_t cap,
                           uint16_t *len)
{
    if (did == UDS_DID_DRIVE_STATE) {
        if (cap < 1u) {
            return UDS_NRC_RESPONSE_TOO_LONG;
        }
        out[0] = (uint8_t)d->state;
        *len = 1u;
        return UDS_NRC_OK;
    }
    const int i = param_by_did(did);
    if (i < 0) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;
    }
    if (cap < 4u) {
        return UDS_NRC_RESPONSE_TOO_LONG;
    }
    uint32_t bits;
    memcpy(&bits, &d->params.values[i], sizeof bits);
    out[0] = (uint8_t)(bits >> 24);
    out[1] = (uint8_t)(bits >> 16);
    out[2] = (uint8_t)(bits >> 8);
    out[3] = (uint8_t)bits;
    *len = 4u;
    return UDS_NRC_OK;
}

uint8_t drive_uds_write_did(struct drive *d, uint16_t did, const uint8_t *data, uint16_t len)
{
    const int i = param_by_did(did);
    if (i < 0) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;
    }
    if (len != 4u) {
        return UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
    }
    if (d->state == FRAMES_STATE_ENABLED) {
        return UDS_NRC_CONDITIONS_NOT_CORRECT;   /* never retune a running loop */
    }
    const uint32_t bits = ((uint32_t)data[0] << 24) | ((uint32_t)data[1] << 16) |
                          ((uint32_t)data[2] << 8) | data[3];
    float value;
    memcpy(&value, &bits, sizeof value);
    struct param_set ps = d->params;
    if (params_set(&ps, (enum param_id)i, value) != FH_OK) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;
    }
    struct core_config cc;
    drive_core_config(&ps, &cc);
    struct core_state cs;
    if (core_config_problem(&cc) != NULL || core_init(&cs, &cc) != FH_OK) {
        return UDS_NRC_REQUEST_OUT_OF_RANGE;   /* in range alone, not with the others */
    }
    d->params = ps;
    d->core_cfg = cc;
    d->core = cs;
    const float *v = ps.values;
    d->watchdog_ticks = (uint32_t)v[PARAM_WATCHDOG_TICKS];
    d->telemetry_decimation = (uint32_t)v[PARAM_TELEMETRY_DECIMATION];
    d->status_decimation = (uint32_t)v[PARAM_STATUS_DECIMATION];
    d->force_cmd_max_n = v[PARAM_FORCE_CMD_MAX_N];
    d->telemetry_count %= d->telemetry_decimation;
    d->status_count %= d->status_decimation;
    d->watchdog_timeout_ns = d->cfg_watchdog_timeout_ns != 0u
        ? d->cfg_watchdog_timeout_ns
        : (uint64_t)((double)d->watchdog_ticks * (double)v[PARAM_PERIOD_S] * 1e9 + 0.5);
    return UDS_NRC_OK;
}

uint8_t drive_uds_session_check(struct drive *d, uint8_t session)
{
    if (session == UDS_SESSION_PROGRAMMING && d->state == FRAMES_STATE_ENABLED) {
        return UDS_NRC_CONDITIONS_NOT_CORRECT;
    }
    return UDS_NRC_OK;
}
