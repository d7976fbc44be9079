/*
 * forcehil proto: typed, node-aware wrappers over the generated codec (gen/forcehil_can).
 * Node n (1..15) uses DBC identifier - 1 + n. Physical values are clamped to the
 * signal's range before encoding (a telemetry value saturates, it never wraps).
 */
#ifndef FH_FRAMES_H
#define FH_FRAMES_H

#include <stdbool.h>
#include <stdint.h>

#include "e2e_params.h"
#include "fh_can_frame.h"
#include "forcehil_can.h"

#define FRAMES_NODE_MIN 1u
#define FRAMES_NODE_MAX 15u
#define FRAMES_COUNTER_MAX 1048575u   /* 20-bit STATUS_COUNTERS fields */

enum frames_msg {
    FRAMES_MSG_COMMAND = 0,
    FRAMES_MSG_SENSOR,
    FRAMES_MSG_ACTUATION,
    FRAMES_MSG_STATUS,
    FRAMES_MSG_STATUS_COUNTERS,
    FRAMES_MSG_TELEMETRY_FORCE,
    FRAMES_MSG_TELEMETRY_CTRL,
    FRAMES_MSG_COUNT
};

/* Wire values: the DBC's value tables, through the generated codec's macros. */
#define FRAMES_TICK_MASK E2E_SENSOR_COUNTER_MASK       /* SENSOR.tick, ACTUATION.tick */
#define FRAMES_TICK_HALF ((FRAMES_TICK_MASK >> 1) + 1u) /* this far back or more is "ahead" */
#define FRAMES_SEQ_MASK E2E_COMMAND_COUNTER_MASK        /* COMMAND.seq */
enum frames_mode { FRAMES_MODE_DISABLE = FORCEHIL_CAN_COMMAND_MODE_DISABLE_CHOICE,
                   FRAMES_MODE_FORCE = FORCEHIL_CAN_COMMAND_MODE_FORCE_CHOICE };
enum frames_state { FRAMES_STATE_BOOT = FORCEHIL_CAN_STATUS_STATE_BOOT_CHOICE,
                    FRAMES_STATE_IDLE = FORCEHIL_CAN_STATUS_STATE_IDLE_CHOICE,
                    FRAMES_STATE_ENABLED = FORCEHIL_CAN_STATUS_STATE_ENABLED_CHOICE,
                    FRAMES_STATE_FAULT = FORCEHIL_CAN_STATUS_STATE_FAULT_CHOICE };
enum frames_fault {
    FRAMES_FAULT_NONE = FORCEHIL_CAN_STATUS_FAULT_CODE_NONE_CHOICE,
    FRAMES_FAULT_SENSOR_TIMEOUT = FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_TIMEOUT_CHOICE,
    FRAMES_FAULT_SENSOR_GAP = FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_GAP_CHOICE,
    FRAMES_FAULT_SENSOR_CORRUPT = FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_CORRUPT_CHOICE,
    FRAMES_FAULT_SENSOR_IMPLAUSIBLE = FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_IMPLAUSIBLE_CHOICE,
    FRAMES_FAULT_SENSOR_SEQUENCE = FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_SEQUENCE_CHOICE,
    FRAMES_FAULT_SENSOR_CONFLICT = FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_CONFLICT_CHOICE,
    FRAMES_FAULT_SENSOR_CRC = FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_CRC_CHOICE,
    FRAMES_FAULT_NUMERIC = FORCEHIL_CAN_STATUS_FAULT_CODE_NUMERIC_CHOICE,
    FRAMES_FAULT_COMMAND_INVALID = FORCEHIL_CAN_STATUS_FAULT_CODE_COMMAND_INVALID_CHOICE,
    FRAMES_FAULT_BUS_FLOOD = FORCEHIL_CAN_STATUS_FAULT_CODE_BUS_FLOOD_CHOICE,
};

struct frames_command {
    uint8_t mode;          /* raw: values other than enum frames_mode are possible */
    bool clear_fault;
    uint8_t seq;
    float force_cmd_n;
};

struct frames_sensor {
    uint32_t tick;         /* FRAMES_TICK_MASK bits: the E2E alive counter */
    int64_t pos_raw;       /* encoder counts of 1e-11 m; a float cannot hold them */
};

struct frames_actuation {
    uint32_t tick;
    float i_ref_a;
    bool saturated;
    uint8_t state;
};

struct frames_status {
    uint8_t state;
    uint8_t fault_code;
    uint8_t fw_major, fw_minor, fw_patch;
    uint8_t heartbeat;
    uint16_t tick_lo;
};

struct frames_status_counters {
    uint32_t late, missing, malformed;   /* clamped to FRAMES_COUNTER_MAX */
};

struct frames_telemetry_force {
    uint16_t tick_lo;
    float force_hat_n;
    float dist_hat_n;
};

struct frames_telemetry_ctrl {
    uint16_t tick_lo;
    float acc_ref_m_per_s2;
    float exec_time_us;
};

/**
 * Identifier of msg for node_id.
 * @retval 0 *id set
 * @retval FH_ERR_INVAL NULL id or msg out of range
 * @retval FH_ERR_RANGE node_id outside 1..15
 */
int frames_id(enum frames_msg msg, uint8_t node_id, uint32_t *id);

/**
 * Which message of node_id the identifier is.
 * @retval 0 *msg set
 * @retval FH_ERR_INVAL NULL msg
 * @retval FH_ERR_RANGE node_id outside 1..15
 * @retval FH_ERR_ID not one of this node's identifiers
 */
int frames_classify(uint32_t id, uint8_t node_id, enum frames_msg *msg);

/* pack: @retval 0 frame filled (id, dlc 8, data; SENSOR, ACTUATION and COMMAND with
 *       their E2E CRC); FH_ERR_INVAL NULL pointer; FH_ERR_RANGE bad node_id.
 * unpack: @retval 0 decoded; FH_ERR_INVAL NULL pointer; FH_ERR_RANGE bad node_id;
 *       FH_ERR_ID identifier is not this message of node_id; FH_ERR_DLC dlc != 8;
 *       FH_ERR_CRC a protected message whose CRC does not hold (*m untouched). */
int frames_pack_command(struct fh_can_frame *f, uint8_t node_id, const struct frames_command *m);
int frames_unpack_command(const struct fh_can_frame *f, uint8_t node_id, struct frames_command *m);
int frames_pack_sensor(struct fh_can_frame *f, uint8_t node_id, const struct frames_sensor *m);
int frames_unpack_sensor(const struct fh_can_frame *f, uint8_t node_id, struct frames_sensor *m);
int frames_pack_actuation(struct fh_can_frame *f, uint8_t node_id, const struct frames_actuation *m);
int frames_unpack_actuation(const struct fh_can_frame *f, uint8_t node_id, struct frames_actuation *m);
int frames_pack_status(struct fh_can_frame *f, uint8_t node_id, const struct frames_status *m);
int frames_unpack_status(const struct fh_can_frame *f, uint8_t node_id, struct frames_status *m);
int frames_pack_status_counters(struct fh_can_frame *f, uint8_t node_id,
                                const struct frames_status_counters *m);
int frames_unpack_status_counters(const struct fh_can_frame *f, uint8_t node_id,
                                  struct frames_status_counters *m);
int frames_pack_telemetry_force(struct fh_can_frame *f, uint8_t node_id,
                                const struct frames_telemetry_force *m);
int frames_unpack_telemetry_force(const struct fh_can_frame *f, uint8_t node_id,
                                  struct frames_telemetry_force *m);
int frames_pack_telemetry_ctrl(struct fh_can_frame *f, uint8_t node_id,
                               const struct frames_telemetry_ctrl *m);
int frames_unpack_telemetry_ctrl(const struct fh_can_frame *f, uint8_t node_id,
                                 struct frames_telemetry_ctrl *m);

/** Position in m of a raw count difference (exact integer first, one float rounding). */
float frames_pos_delta_m(int64_t pos_raw, int64_t pos_raw_ref);

#endif
