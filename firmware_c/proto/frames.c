#include "frames.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "e2e.h"
#include "fh_err.h"
#include "forcehil_can.h"

static const uint32_t base_id[FRAMES_MSG_COUNT] = {
    [FRAMES_MSG_COMMAND] = FORCEHIL_CAN_COMMAND_FRAME_ID,
    [FRAMES_MSG_SENSOR] = FORCEHIL_CAN_SENSOR_FRAME_ID,
    [FRAMES_MSG_ACTUATION] = FORCEHIL_CAN_ACTUATION_FRAME_ID,
    [FRAMES_MSG_STATUS] = FORCEHIL_CAN_STATUS_FRAME_ID,
    [FRAMES_MSG_STATUS_COUNTERS] = FORCEHIL_CAN_STATUS_COUNTERS_FRAME_ID,
    [FRAMES_MSG_TELEMETRY_FORCE] = FORCEHIL_CAN_TELEMETRY_FORCE_FRAME_ID,
    [FRAMES_MSG_TELEMETRY_CTRL] = FORCEHIL_CAN_TELEMETRY_CTRL_FRAME_ID,
};

static bool node_ok(uint8_t node_id)
{
    return node_id >= FRAMES_NODE_MIN && node_id <= FRAMES_NODE_MAX;
}

int frames_id(enum frames_msg msg, uint8_t node_id, uint32_t *id)
{
    if (id == NULL || (unsigned)msg >= FRAMES_MSG_COUNT) {
        return FH_ERR_INVAL;
    }
    if (!node_ok(node_id)) {
        return FH_ERR_RANGE;
    }
    *id = base_id[msg] - 1u + node_id;
    return FH_OK;
}

int frames_classify(uint32_t id, uint8_t node_id, enum frames_msg *msg)
{
    if (msg == NULL) {
        return FH_ERR_INVAL;
    }
    if (!node_ok(node_id)) {
        return FH_ERR_RANGE;
    }
    for (unsigned i = 0; i < FRAMES_MSG_COUNT; i++) {
        if (base_id[i] - 1u + node_id == id) {
            *msg = (enum frames_msg)i;
            return FH_OK;
        }
    }
    return FH_ERR_ID;
}

/* Clamp to [lo, hi]; NaN becomes 0 so the float-to-integer cast is always defined.
 * The bounds used below sit a little inside each signal's range, because the float
 * division in the generated encoder can round a value at the very edge past it. */
static float clampf(float v, float lo, float hi)
{
    if (!(v == v)) {
        return 0.0f;
    }
    return v < lo ? lo : (v > hi ? hi : v);
}

static int begin_pack(struct fh_can_frame *f, uint8_t node_id, const void *m, enum frames_msg msg)
{
    if (f == NULL || m == NULL) {
        return FH_ERR_INVAL;
    }
    int err = frames_id(msg, node_id, &f->id);
    if (err != FH_OK) {
        return err;
    }
    f->dlc = 8u;
    memset(f->data, 0, sizeof f->data);
    return FH_OK;
}

static int begin_unpack(const struct fh_can_frame *f, uint8_t node_id, const void *m,
                        enum frames_msg msg)
{
    if (f == NULL || m == NULL) {
        return FH_ERR_INVAL;
    }
    uint32_t id;
    int err = frames_id(msg, node_id, &id);
    if (err != FH_OK) {
        return err;
    }
    if (f->id != id) {
        return FH_ERR_ID;
    }
    return f->dlc == 8u ? FH_OK : FH_ERR_DLC;
}

/* The generated pack/unpack only fail on a short buffer, which cannot happen here. */
static int gen_result(int rc)
{
    return rc < 0 ? FH_ERR_INVAL : FH_OK;
}

/* E2E: the CRC goes in last, over everything else the frame carries. */
static int protect(struct fh_can_frame *f, int rc, unsigned crc_byte)
{
    if (rc < 0) {
        return FH_ERR_INVAL;
    }
    f->data[crc_byte] = e2e_frame_crc(f->id, f->data, crc_byte);
    return FH_OK;
}

static int check_crc(const struct fh_can_frame *f, unsigned crc_byte)
{
    return f->data[crc_byte] == e2e_frame_crc(f->id, f->data, crc_byte) ? FH_OK : FH_ERR_CRC;
}

int frames_pack_command(struct fh_can_frame *f, uint8_t node_id, const struct frames_command *m)
{
    int err = begin_pack(f, node_id, m, FRAMES_MSG_COMMAND);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_command_t g = {
        .mode = (uint8_t)(m->mode & 0x0fu),
        .clear_fault = m->clear_fault ? 1u : 0u,
        .seq = m->seq,
        .force_cmd_n = forcehil_can_command_force_cmd_n_encode(
            clampf(m->force_cmd_n, -2147.48f, 2147.48f)),
    };
    return protect(f, forcehil_can_command_pack(f->data, &g, sizeof f->data), E2E_COMMAND_CRC_BYTE);
}

int frames_unpack_command(const struct fh_can_frame *f, uint8_t node_id, struct frames_command *m)
{
    int err = begin_unpack(f, node_id, m, FRAMES_MSG_COMMAND);
    if (err == FH_OK) {
        err = check_crc(f, E2E_COMMAND_CRC_BYTE);
    }
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_command_t g;
    err = gen_result(forcehil_can_command_unpack(&g, f->data, f->dlc));
    if (err != FH_OK) {
        return err;
    }
    m->mode = g.mode;
    m->clear_fault = g.clear_fault != 0u;
    m->seq = g.seq;
    m->force_cmd_n = forcehil_can_command_force_cmd_n_decode(g.force_cmd_n);
    return FH_OK;
}

int frames_pack_sensor(struct fh_can_frame *f, uint8_t node_id, const struct frames_sensor *m)
{
    int err = begin_pack(f, node_id, m, FRAMES_MSG_SENSOR);
    if (err != FH_OK) {
        return err;
    }
    int64_t raw = m->pos_raw;
    if (raw < -549755813888LL) {
        raw = -549755813888LL;
    } else if (raw > 549755813887LL) {
        raw = 549755813887LL;
    }
    struct forcehil_can_sensor_t g = { .tick = m->tick & FRAMES_TICK_MASK, .pos_m = raw };
    return protect(f, forcehil_can_sensor_pack(f->data, &g, sizeof f->data), E2E_SENSOR_CRC_BYTE);
}

int frames_unpack_sensor(const struct fh_can_frame *f, uint8_t node_id, struct frames_sensor *m)
{
    int err = begin_unpack(f, node_id, m, FRAMES_MSG_SENSOR);
    if (err == FH_OK) {
        err = check_crc(f, E2E_SENSOR_CRC_BYTE);
    }
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_sensor_t g;
    err = gen_result(forcehil_can_sensor_unpack(&g, f->data, f->dlc));
    if (err != FH_OK) {
        return err;
    }
    m->tick = g.tick;
    m->pos_raw = g.pos_m;
    return FH_OK;
}

int frames_pack_actuation(struct fh_can_frame *f, uint8_t node_id, const struct frames_actuation *m)
{
    int err = begin_pack(f, node_id, m, FRAMES_MSG_ACTUATION);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_actuation_t g = {
        .tick = m->tick & FRAMES_TICK_MASK,
        .i_ref_a = forcehil_can_actuation_i_ref_a_encode(
            clampf(m->i_ref_a, -214.748f, 214.748f)),
        .saturated = m->saturated ? 1u : 0u,
        .state = (uint8_t)(m->state & 0x0fu),
    };
    return protect(f, forcehil_can_actuation_pack(f->data, &g, sizeof f->data),
                   E2E_ACTUATION_CRC_BYTE);
}

int frames_unpack_actuation(const struct fh_can_frame *f, uint8_t node_id, struct frames_actuation *m)
{
    int err = begin_unpack(f, node_id, m, FRAMES_MSG_ACTUATION);
    if (err == FH_OK) {
        err = check_crc(f, E2E_ACTUATION_CRC_BYTE);
    }
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_actuation_t g;
    err = gen_result(forcehil_can_actuation_unpack(&g, f->data, f->dlc));
    if (err != FH_OK) {
        return err;
    }
    m->tick = g.tick;
    m->i_ref_a = forcehil_can_actuation_i_ref_a_decode(g.i_ref_a);
    m->saturated = g.saturated != 0u;
    m->state = g.state;
    return FH_OK;
}

int frames_pack_status(struct fh_can_frame *f, uint8_t node_id, const struct frames_status *m)
{
    int err = begin_pack(f, node_id, m, FRAMES_MSG_STATUS);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_status_t g = {
        .state = (uint8_t)(m->state & 0x0fu),
        .fault_code = m->fault_code,
        .fw_major = m->fw_major,
        .fw_minor = m->fw_minor,
        .fw_patch = m->fw_patch,
        .heartbeat = m->heartbeat,
        .tick_lo = m->tick_lo,
    };
    return gen_result(forcehil_can_status_pack(f->data, &g, sizeof f->data));
}

int frames_unpack_status(const struct fh_can_frame *f, uint8_t node_id, struct frames_status *m)
{
    int err = begin_unpack(f, node_id, m, FRAMES_MSG_STATUS);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_status_t g;
    err = gen_result(forcehil_can_status_unpack(&g, f->data, f->dlc));
    if (err != FH_OK) {
        return err;
    }
    m->state = g.state;
    m->fault_code = g.fault_code;
    m->fw_major = g.fw_major;
    m->fw_minor = g.fw_minor;
    m->fw_patch = g.fw_patch;
    m->heartbeat = g.heartbeat;
    m->tick_lo = g.tick_lo;
    return FH_OK;
}

static uint32_t counter(uint32_t v)
{
    return v > FRAMES_COUNTER_MAX ? FRAMES_COUNTER_MAX : v;
}

int frames_pack_status_counters(struct fh_can_frame *f, uint8_t node_id,
                                const struct frames_status_counters *m)
{
    int err = begin_pack(f, node_id, m, FRAMES_MSG_STATUS_COUNTERS);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_status_counters_t g = {
        .late = counter(m->late),
        .missing = counter(m->missing),
        .malformed = counter(m->malformed),
    };
    return gen_result(forcehil_can_status_counters_pack(f->data, &g, sizeof f->data));
}

int frames_unpack_status_counters(const struct fh_can_frame *f, uint8_t node_id,
                                  struct frames_status_counters *m)
{
    int err = begin_unpack(f, node_id, m, FRAMES_MSG_STATUS_COUNTERS);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_status_counters_t g;
    err = gen_result(forcehil_can_status_counters_unpack(&g, f->data, f->dlc));
    if (err != FH_OK) {
        return err;
    }
    m->late = g.late;
    m->missing = g.missing;
    m->malformed = g.malformed;
    return FH_OK;
}

int frames_pack_telemetry_force(struct fh_can_frame *f, uint8_t node_id,
                                const struct frames_telemetry_force *m)
{
    int err = begin_pack(f, node_id, m, FRAMES_MSG_TELEMETRY_FORCE);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_telemetry_force_t g = {
        .tick_lo = m->tick_lo,
        .force_hat_n = forcehil_can_telemetry_force_force_hat_n_encode(
            clampf(m->force_hat_n, -83.886f, 83.886f)),
        .dist_hat_n = forcehil_can_telemetry_force_dist_hat_n_encode(
            clampf(m->dist_hat_n, -838.86f, 838.86f)),
    };
    return gen_result(forcehil_can_telemetry_force_pack(f->data, &g, sizeof f->data));
}

int frames_unpack_telemetry_force(const struct fh_can_frame *f, uint8_t node_id,
                                  struct frames_telemetry_force *m)
{
    int err = begin_unpack(f, node_id, m, FRAMES_MSG_TELEMETRY_FORCE);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_telemetry_force_t g;
    err = gen_result(forcehil_can_telemetry_force_unpack(&g, f->data, f->dlc));
    if (err != FH_OK) {
        return err;
    }
    m->tick_lo = g.tick_lo;
    m->force_hat_n = forcehil_can_telemetry_force_force_hat_n_decode(g.force_hat_n);
    m->dist_hat_n = forcehil_can_telemetry_force_dist_hat_n_decode(g.dist_hat_n);
    return FH_OK;
}

int frames_pack_telemetry_ctrl(struct fh_can_frame *f, uint8_t node_id,
                               const struct frames_telemetry_ctrl *m)
{
    int err = begin_pack(f, node_id, m, FRAMES_MSG_TELEMETRY_CTRL);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_telemetry_ctrl_t g = {
        .tick_lo = m->tick_lo,
        .acc_ref_m_per_s2 = forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_encode(
            clampf(m->acc_ref_m_per_s2, -21474.8f, 21474.8f)),
        .exec_time_us = forcehil_can_telemetry_ctrl_exec_time_us_encode(
            clampf(m->exec_time_us, 0.0f, 655.34f)),
    };
    return gen_result(forcehil_can_telemetry_ctrl_pack(f->data, &g, sizeof f->data));
}

int frames_unpack_telemetry_ctrl(const struct fh_can_frame *f, uint8_t node_id,
                                 struct frames_telemetry_ctrl *m)
{
    int err = begin_unpack(f, node_id, m, FRAMES_MSG_TELEMETRY_CTRL);
    if (err != FH_OK) {
        return err;
    }
    struct forcehil_can_telemetry_ctrl_t g;
    err = gen_result(forcehil_can_telemetry_ctrl_unpack(&g, f->data, f->dlc));
    if (err != FH_OK) {
        return err;
    }
    m->tick_lo = g.tick_lo;
    m->acc_ref_m_per_s2 = forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_decode(g.acc_ref_m_per_s2);
    m->exec_time_us = forcehil_can_telemetry_ctrl_exec_time_us_decode(g.exec_time_us);
    return FH_OK;
}

float frames_pos_delta_m(int64_t pos_raw, int64_t pos_raw_ref)
{
    return forcehil_can_sensor_pos_m_decode(pos_raw - pos_raw_ref);
}
