/**
 * @file forcehil_can.h
 *

 *
 * @copyright Copyright (c) 2018-2019 Erik Moqvist
 *
 * @par License
 * The MIT License (MIT)
 *
 * Permission is hereby granted, free of charge, to any person
 * obtaining a copy of this software and associated documentation
 * files (the "Software"), to deal in the Software without
 * restriction, including without limitation the rights to use, copy,
 * modify, merge, publish, distribute, sublicense, and/or sell copies
 * of the Software, and to permit persons to whom the Software is
 * furnished to do so, subject to the following conditions:
 *
 * The above copyright notice and this permission notice shall be
 * included in all copies or substantial portions of the Software.
 *
 * THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND,
 * EXPRESS OR IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF
 * MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND
 * NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS
 * BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER LIABILITY, WHETHER IN AN
 * ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM, OUT OF OR IN
 * CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
 * SOFTWARE.
 */

#ifndef FORCEHIL_CAN_H
#define FORCEHIL_CAN_H

#ifdef __cplusplus
extern "C" {
#endif

#include <stdint.h>
#include <stdbool.h>
#include <stddef.h>

#ifndef EINVAL
#    define EINVAL 22
#endif

/* Frame ids. */
#define FORCEHIL_CAN_COMMAND_FRAME_ID (0x11u)
#define FORCEHIL_CAN_SENSOR_FRAME_ID (0x21u)
#define FORCEHIL_CAN_ACTUATION_FRAME_ID (0x31u)
#define FORCEHIL_CAN_STATUS_FRAME_ID (0x41u)
#define FORCEHIL_CAN_STATUS_COUNTERS_FRAME_ID (0x51u)
#define FORCEHIL_CAN_TELEMETRY_FORCE_FRAME_ID (0x61u)
#define FORCEHIL_CAN_TELEMETRY_CTRL_FRAME_ID (0x71u)
#define FORCEHIL_CAN_UDS_REQUEST_FRAME_ID (0x701u)
#define FORCEHIL_CAN_UDS_RESPONSE_FRAME_ID (0x781u)

/* Frame lengths in bytes. */
#define FORCEHIL_CAN_COMMAND_LENGTH (8u)
#define FORCEHIL_CAN_SENSOR_LENGTH (8u)
#define FORCEHIL_CAN_ACTUATION_LENGTH (8u)
#define FORCEHIL_CAN_STATUS_LENGTH (8u)
#define FORCEHIL_CAN_STATUS_COUNTERS_LENGTH (8u)
#define FORCEHIL_CAN_TELEMETRY_FORCE_LENGTH (8u)
#define FORCEHIL_CAN_TELEMETRY_CTRL_LENGTH (8u)
#define FORCEHIL_CAN_UDS_REQUEST_LENGTH (8u)
#define FORCEHIL_CAN_UDS_RESPONSE_LENGTH (8u)

/* Extended or standard frame types. */
#define FORCEHIL_CAN_COMMAND_IS_EXTENDED (0)
#define FORCEHIL_CAN_SENSOR_IS_EXTENDED (0)
#define FORCEHIL_CAN_ACTUATION_IS_EXTENDED (0)
#define FORCEHIL_CAN_STATUS_IS_EXTENDED (0)
#define FORCEHIL_CAN_STATUS_COUNTERS_IS_EXTENDED (0)
#define FORCEHIL_CAN_TELEMETRY_FORCE_IS_EXTENDED (0)
#define FORCEHIL_CAN_TELEMETRY_CTRL_IS_EXTENDED (0)
#define FORCEHIL_CAN_UDS_REQUEST_IS_EXTENDED (0)
#define FORCEHIL_CAN_UDS_RESPONSE_IS_EXTENDED (0)

/* Frame cycle times in milliseconds. */


/* Signal choices. */
#define FORCEHIL_CAN_COMMAND_MODE_DISABLE_CHOICE (0u)
#define FORCEHIL_CAN_COMMAND_MODE_FORCE_CHOICE (1u)

#define FORCEHIL_CAN_ACTUATION_STATE_BOOT_CHOICE (0u)
#define FORCEHIL_CAN_ACTUATION_STATE_IDLE_CHOICE (1u)
#define FORCEHIL_CAN_ACTUATION_STATE_ENABLED_CHOICE (2u)
#define FORCEHIL_CAN_ACTUATION_STATE_FAULT_CHOICE (3u)

#define FORCEHIL_CAN_STATUS_STATE_BOOT_CHOICE (0u)
#define FORCEHIL_CAN_STATUS_STATE_IDLE_CHOICE (1u)
#define FORCEHIL_CAN_STATUS_STATE_ENABLED_CHOICE (2u)
#define FORCEHIL_CAN_STATUS_STATE_FAULT_CHOICE (3u)

#define FORCEHIL_CAN_STATUS_FAULT_CODE_NONE_CHOICE (0u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_TIMEOUT_CHOICE (16u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_GAP_CHOICE (17u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_CORRUPT_CHOICE (18u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_IMPLAUSIBLE_CHOICE (19u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_SEQUENCE_CHOICE (20u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_CONFLICT_CHOICE (21u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_SENSOR_CRC_CHOICE (22u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_NUMERIC_CHOICE (32u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_COMMAND_INVALID_CHOICE (48u)
#define FORCEHIL_CAN_STATUS_FAULT_CODE_BUS_FLOOD_CHOICE (64u)

/* Frame Names. */
#define FORCEHIL_CAN_COMMAND_NAME "COMMAND"
#define FORCEHIL_CAN_SENSOR_NAME "SENSOR"
#define FORCEHIL_CAN_ACTUATION_NAME "ACTUATION"
#define FORCEHIL_CAN_STATUS_NAME "STATUS"
#define FORCEHIL_CAN_STATUS_COUNTERS_NAME "STATUS_COUNTERS"
#define FORCEHIL_CAN_TELEMETRY_FORCE_NAME "TELEMETRY_FORCE"
#define FORCEHIL_CAN_TELEMETRY_CTRL_NAME "TELEMETRY_CTRL"
#define FORCEHIL_CAN_UDS_REQUEST_NAME "UDS_REQUEST"
#define FORCEHIL_CAN_UDS_RESPONSE_NAME "UDS_RESPONSE"

/* Signal Names. */
#define FORCEHIL_CAN_COMMAND_MODE_NAME "mode"
#define FORCEHIL_CAN_COMMAND_CLEAR_FAULT_NAME "clear_fault"
#define FORCEHIL_CAN_COMMAND_SEQ_NAME "seq"
#define FORCEHIL_CAN_COMMAND_FORCE_CMD_N_NAME "force_cmd_n"
#define FORCEHIL_CAN_COMMAND_CRC_NAME "crc"
#define FORCEHIL_CAN_SENSOR_TICK_NAME "tick"
#define FORCEHIL_CAN_SENSOR_POS_M_NAME "pos_m"
#define FORCEHIL_CAN_SENSOR_CRC_NAME "crc"
#define FORCEHIL_CAN_ACTUATION_TICK_NAME "tick"
#define FORCEHIL_CAN_ACTUATION_I_REF_A_NAME "i_ref_a"
#define FORCEHIL_CAN_ACTUATION_SATURATED_NAME "saturated"
#define FORCEHIL_CAN_ACTUATION_STATE_NAME "state"
#define FORCEHIL_CAN_ACTUATION_CRC_NAME "crc"
#define FORCEHIL_CAN_STATUS_STATE_NAME "state"
#define FORCEHIL_CAN_STATUS_FAULT_CODE_NAME "fault_code"
#define FORCEHIL_CAN_STATUS_FW_MAJOR_NAME "fw_major"
#define FORCEHIL_CAN_STATUS_FW_MINOR_NAME "fw_minor"
#define FORCEHIL_CAN_STATUS_FW_PATCH_NAME "fw_patch"
#define FORCEHIL_CAN_STATUS_HEARTBEAT_NAME "heartbeat"
#define FORCEHIL_CAN_STATUS_TICK_LO_NAME "tick_lo"
#define FORCEHIL_CAN_STATUS_COUNTERS_LATE_NAME "late"
#define FORCEHIL_CAN_STATUS_COUNTERS_MISSING_NAME "missing"
#define FORCEHIL_CAN_STATUS_COUNTERS_MALFORMED_NAME "malformed"
#define FORCEHIL_CAN_TELEMETRY_FORCE_TICK_LO_NAME "tick_lo"
#define FORCEHIL_CAN_TELEMETRY_FORCE_FORCE_HAT_N_NAME "force_hat_n"
#define FORCEHIL_CAN_TELEMETRY_FORCE_DIST_HAT_N_NAME "dist_hat_n"
#define FORCEHIL_CAN_TELEMETRY_CTRL_TICK_LO_NAME "tick_lo"
#define FORCEHIL_CAN_TELEMETRY_CTRL_ACC_REF_M_PER_S2_NAME "acc_ref_m_per_s2"
#define FORCEHIL_CAN_TELEMETRY_CTRL_EXEC_TIME_US_NAME "exec_time_us"

/**
 * Signals in message COMMAND.
 *
 * Host to drive: operating mode and force command. Takes effect on the next SENSOR tick.
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_command_t {
    /**
     * Range: 0..15 (0..15 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t mode;

    /**
     * Range: 0..1 (0..1 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t clear_fault;

    /**
     * E2E alive counter: incremented by the host for each new COMMAND, wraps. A FORCE command is taken only when seq is 1..127 ahead of the last COMMAND taken; DISABLE and clear_fault, which can only stop the drive, are taken whatever their seq and restart the sequence.
     *
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t seq;

    /**
     * Range: -2147483648..2147483647 (-2147.48365..2147.48365 N)
     * Scale: 1e-06
     * Offset: 0
     */
    int32_t force_cmd_n;

    /**
     * E2E check: CRC-8/SAE-J1850 over the identifier (low byte, high byte) and data bytes 0-6 (protocols/e2e.toml).
     *
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t crc;
};

/**
 * Signals in message SENSOR.
 *
 * Plant to drive, once per control tick: tick counter and encoder position, E2E protected (crc, tick as the alive counter).
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_sensor_t {
    /**
     * The control tick modulo 2^16; also the frame's E2E alive counter: the drive acts only on a tick ahead of the last one it accepted.
     *
     * Range: 0..65535 (0..65535 -)
     * Scale: 1
     * Offset: 0
     */
    uint16_t tick;

    /**
     * Encoder position, already quantized to the encoder resolution.
     *
     * Range: -549755813888..549755813887 (-5.49756..5.49756 m)
     * Scale: 1e-11
     * Offset: 0
     */
    int64_t pos_m;

    /**
     * E2E check: CRC-8/SAE-J1850 over the identifier (low byte, high byte) and data bytes 0-6 (protocols/e2e.toml).
     *
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t crc;
};

/**
 * Signals in message ACTUATION.
 *
 * Drive to plant, one per SENSOR frame: the current reference for the same tick, held by the amplifier until the next one. On entering FAULT without a SENSOR to answer (timeout, untrusted frames, a conflicting stream, an invalid command) the drive sends one at once with i_ref_a 0, state FAULT and the last accepted tick: an amplifier applies a FAULT frame whose CRC holds whatever its tick.
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_actuation_t {
    /**
     * The tick of the SENSOR frame answered (its alive counter, echoed).
     *
     * Range: 0..65535 (0..65535 -)
     * Scale: 1
     * Offset: 0
     */
    uint16_t tick;

    /**
     * Range: -2147483648..2147483647 (-214.74836..214.74836 A)
     * Scale: 1e-07
     * Offset: 0
     */
    int32_t i_ref_a;

    /**
     * Range: 0..1 (0..1 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t saturated;

    /**
     * Range: 0..15 (0..15 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t state;

    /**
     * E2E check: CRC-8/SAE-J1850 over the identifier (low byte, high byte) and data bytes 0-6 (protocols/e2e.toml).
     *
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t crc;
};

/**
 * Signals in message STATUS.
 *
 * Drive heartbeat, on every state change and periodically.
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_status_t {
    /**
     * Range: 0..15 (0..15 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t state;

    /**
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t fault_code;

    /**
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t fw_major;

    /**
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t fw_minor;

    /**
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t fw_patch;

    /**
     * Range: 0..255 (0..255 -)
     * Scale: 1
     * Offset: 0
     */
    uint8_t heartbeat;

    /**
     * Range: 0..65535 (0..65535 -)
     * Scale: 1
     * Offset: 0
     */
    uint16_t tick_lo;
};

/**
 * Signals in message STATUS_COUNTERS.
 *
 * Drive frame counters, sent with every STATUS. They saturate at their maximum.
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_status_counters_t {
    /**
     * SENSOR frames whose tick, and FORCE COMMAND frames whose seq, was not ahead of the last one accepted (copies, replays, stale frames).
     *
     * Range: 0..1048575 (0..1048575 -)
     * Scale: 1
     * Offset: 0
     */
    uint32_t late;

    /**
     * Ticks skipped between accepted SENSOR frames.
     *
     * Range: 0..1048575 (0..1048575 -)
     * Scale: 1
     * Offset: 0
     */
    uint32_t missing;

    /**
     * Frames with a known identifier and a wrong length, a failed CRC or invalid content.
     *
     * Range: 0..1048575 (0..1048575 -)
     * Scale: 1
     * Offset: 0
     */
    uint32_t malformed;
};

/**
 * Signals in message TELEMETRY_FORCE.
 *
 * Drive observer outputs, every telemetry period.
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_telemetry_force_t {
    /**
     * Range: 0..65535 (0..65535 -)
     * Scale: 1
     * Offset: 0
     */
    uint16_t tick_lo;

    /**
     * Range: -8388608..8388607 (-83.88608..83.88607 N)
     * Scale: 1e-05
     * Offset: 0
     */
    int32_t force_hat_n;

    /**
     * Range: -8388608..8388607 (-838.8608..838.8607 N)
     * Scale: 0.0001
     * Offset: 0
     */
    int32_t dist_hat_n;
};

/**
 * Signals in message TELEMETRY_CTRL.
 *
 * Drive controller outputs, every telemetry period.
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_telemetry_ctrl_t {
    /**
     * Range: 0..65535 (0..65535 -)
     * Scale: 1
     * Offset: 0
     */
    uint16_t tick_lo;

    /**
     * Range: -2147483648..2147483647 (-21474.83648..21474.83647 m/s^2)
     * Scale: 1e-05
     * Offset: 0
     */
    int32_t acc_ref_m_per_s2;

    /**
     * Firmware time spent in the control step for this tick.
     *
     * Range: 0..65535 (0..655.35 us)
     * Scale: 0.01
     * Offset: 0
     */
    uint16_t exec_time_us;
};

/**
 * Signals in message UDS_REQUEST.
 *
 * Host to drive: UDS (ISO 14229) requests in ISO-TP (ISO 15765-2) frames, padded to 8 bytes with 0xCC. Node n uses 0x700 + n.
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_uds_request_t {
    /**
     * Dummy signal in empty message.
     */
    uint8_t dummy;
};

/**
 * Signals in message UDS_RESPONSE.
 *
 * Drive to host: UDS responses in ISO-TP frames, padded to 8 bytes with 0xCC. Node n uses 0x780 + n.
 *
 * All signal values are as on the CAN bus.
 */
struct forcehil_can_uds_response_t {
    /**
     * Dummy signal in empty message.
     */
    uint8_t dummy;
};

/**
 * Pack message COMMAND.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_command_pack(
    uint8_t *dst_p,
    const struct forcehil_can_command_t *src_p,
    size_t size);

/**
 * Unpack message COMMAND.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_command_unpack(
    struct forcehil_can_command_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from COMMAND.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_command_init(struct forcehil_can_command_t *msg_p);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_command_mode_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_command_mode_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_mode_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_mode_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_command_clear_fault_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_command_clear_fault_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_clear_fault_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_clear_fault_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_command_seq_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_command_seq_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_seq_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_seq_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
int32_t forcehil_can_command_force_cmd_n_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_command_force_cmd_n_decode(int32_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_force_cmd_n_is_in_range(int32_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_force_cmd_n_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_command_crc_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_command_crc_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_crc_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_command_crc_is_in_phys_range(float value);

/**
 * Pack message SENSOR.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_sensor_pack(
    uint8_t *dst_p,
    const struct forcehil_can_sensor_t *src_p,
    size_t size);

/**
 * Unpack message SENSOR.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_sensor_unpack(
    struct forcehil_can_sensor_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from SENSOR.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_sensor_init(struct forcehil_can_sensor_t *msg_p);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint16_t forcehil_can_sensor_tick_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_sensor_tick_decode(uint16_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_sensor_tick_is_in_range(uint16_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_sensor_tick_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
int64_t forcehil_can_sensor_pos_m_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_sensor_pos_m_decode(int64_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_sensor_pos_m_is_in_range(int64_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_sensor_pos_m_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_sensor_crc_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_sensor_crc_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_sensor_crc_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_sensor_crc_is_in_phys_range(float value);

/**
 * Pack message ACTUATION.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_actuation_pack(
    uint8_t *dst_p,
    const struct forcehil_can_actuation_t *src_p,
    size_t size);

/**
 * Unpack message ACTUATION.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_actuation_unpack(
    struct forcehil_can_actuation_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from ACTUATION.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_actuation_init(struct forcehil_can_actuation_t *msg_p);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint16_t forcehil_can_actuation_tick_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_actuation_tick_decode(uint16_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_tick_is_in_range(uint16_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_tick_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
int32_t forcehil_can_actuation_i_ref_a_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_actuation_i_ref_a_decode(int32_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_i_ref_a_is_in_range(int32_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_i_ref_a_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_actuation_saturated_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_actuation_saturated_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_saturated_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_saturated_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_actuation_state_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_actuation_state_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_state_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_state_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_actuation_crc_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_actuation_crc_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_crc_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_actuation_crc_is_in_phys_range(float value);

/**
 * Pack message STATUS.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_status_pack(
    uint8_t *dst_p,
    const struct forcehil_can_status_t *src_p,
    size_t size);

/**
 * Unpack message STATUS.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_status_unpack(
    struct forcehil_can_status_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from STATUS.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_status_init(struct forcehil_can_status_t *msg_p);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_status_state_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_state_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_state_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_state_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_status_fault_code_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_fault_code_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_fault_code_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_fault_code_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_status_fw_major_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_fw_major_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_fw_major_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_fw_major_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_status_fw_minor_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_fw_minor_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_fw_minor_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_fw_minor_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_status_fw_patch_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_fw_patch_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_fw_patch_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_fw_patch_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint8_t forcehil_can_status_heartbeat_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_heartbeat_decode(uint8_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_heartbeat_is_in_range(uint8_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_heartbeat_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint16_t forcehil_can_status_tick_lo_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_tick_lo_decode(uint16_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_tick_lo_is_in_range(uint16_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_tick_lo_is_in_phys_range(float value);

/**
 * Pack message STATUS_COUNTERS.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_status_counters_pack(
    uint8_t *dst_p,
    const struct forcehil_can_status_counters_t *src_p,
    size_t size);

/**
 * Unpack message STATUS_COUNTERS.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_status_counters_unpack(
    struct forcehil_can_status_counters_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from STATUS_COUNTERS.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_status_counters_init(struct forcehil_can_status_counters_t *msg_p);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint32_t forcehil_can_status_counters_late_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_counters_late_decode(uint32_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_counters_late_is_in_range(uint32_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_counters_late_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint32_t forcehil_can_status_counters_missing_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_counters_missing_decode(uint32_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_counters_missing_is_in_range(uint32_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_counters_missing_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint32_t forcehil_can_status_counters_malformed_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_status_counters_malformed_decode(uint32_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_counters_malformed_is_in_range(uint32_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_status_counters_malformed_is_in_phys_range(float value);

/**
 * Pack message TELEMETRY_FORCE.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_telemetry_force_pack(
    uint8_t *dst_p,
    const struct forcehil_can_telemetry_force_t *src_p,
    size_t size);

/**
 * Unpack message TELEMETRY_FORCE.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_telemetry_force_unpack(
    struct forcehil_can_telemetry_force_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from TELEMETRY_FORCE.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_telemetry_force_init(struct forcehil_can_telemetry_force_t *msg_p);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint16_t forcehil_can_telemetry_force_tick_lo_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_telemetry_force_tick_lo_decode(uint16_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_force_tick_lo_is_in_range(uint16_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_force_tick_lo_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
int32_t forcehil_can_telemetry_force_force_hat_n_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_telemetry_force_force_hat_n_decode(int32_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_force_force_hat_n_is_in_range(int32_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_force_force_hat_n_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
int32_t forcehil_can_telemetry_force_dist_hat_n_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_telemetry_force_dist_hat_n_decode(int32_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_force_dist_hat_n_is_in_range(int32_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_force_dist_hat_n_is_in_phys_range(float value);

/**
 * Pack message TELEMETRY_CTRL.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_telemetry_ctrl_pack(
    uint8_t *dst_p,
    const struct forcehil_can_telemetry_ctrl_t *src_p,
    size_t size);

/**
 * Unpack message TELEMETRY_CTRL.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_telemetry_ctrl_unpack(
    struct forcehil_can_telemetry_ctrl_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from TELEMETRY_CTRL.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_telemetry_ctrl_init(struct forcehil_can_telemetry_ctrl_t *msg_p);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint16_t forcehil_can_telemetry_ctrl_tick_lo_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_telemetry_ctrl_tick_lo_decode(uint16_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_ctrl_tick_lo_is_in_range(uint16_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_ctrl_tick_lo_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
int32_t forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_decode(int32_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_is_in_range(int32_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_is_in_phys_range(float value);

/**
 * Encode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to encode.
 *
 * @return Encoded signal.
 */
uint16_t forcehil_can_telemetry_ctrl_exec_time_us_encode(float value);

/**
 * Decode given signal by applying scaling and offset.
 *
 * @param[in] value Signal to decode.
 *
 * @return Decoded signal.
 */
float forcehil_can_telemetry_ctrl_exec_time_us_decode(uint16_t value);

/**
 * Check that given signal is in allowed range.
 *
 * @param[in] value Signal to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_ctrl_exec_time_us_is_in_range(uint16_t value);

/**
 * Check that given physical value is in allowed range before encoding.
 *
 * Use this BEFORE calling _encode() to avoid silent integer overflow:
 *   encode(-1.0) on a [0,100] signal wraps to 255 and passes is_in_range().
 *   is_in_phys_range(-1.0) correctly returns false.
 *
 * @param[in] value Physical signal value to check.
 *
 * @return true if in range, false otherwise.
 */
bool forcehil_can_telemetry_ctrl_exec_time_us_is_in_phys_range(float value);

/**
 * Pack message UDS_REQUEST.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_uds_request_pack(
    uint8_t *dst_p,
    const struct forcehil_can_uds_request_t *src_p,
    size_t size);

/**
 * Unpack message UDS_REQUEST.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_uds_request_unpack(
    struct forcehil_can_uds_request_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from UDS_REQUEST.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_uds_request_init(struct forcehil_can_uds_request_t *msg_p);

/**
 * Pack message UDS_RESPONSE.
 *
 * @param[out] dst_p Buffer to pack the message into.
 * @param[in] src_p Data to pack.
 * @param[in] size Size of dst_p.
 *
 * @return Size of packed data, or negative error code.
 */
int forcehil_can_uds_response_pack(
    uint8_t *dst_p,
    const struct forcehil_can_uds_response_t *src_p,
    size_t size);

/**
 * Unpack message UDS_RESPONSE.
 *
 * @param[out] dst_p Object to unpack the message into.
 * @param[in] src_p Message to unpack.
 * @param[in] size Size of src_p.
 *
 * @return zero(0) or negative error code.
 */
int forcehil_can_uds_response_unpack(
    struct forcehil_can_uds_response_t *dst_p,
    const uint8_t *src_p,
    size_t size);

/**
 * Init message fields to default values from UDS_RESPONSE.
 *
 * @param[in] msg_p Message to init.
 *
 * @return zero(0) on success or (-1) in case of nullptr argument.
 */
int forcehil_can_uds_response_init(struct forcehil_can_uds_response_t *msg_p);


#ifdef __cplusplus
}
#endif

#endif
