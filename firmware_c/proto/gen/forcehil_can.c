/**
 * @file forcehil_can.c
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

#include <math.h>
#include <string.h>

#include "forcehil_can.h"

static inline uint8_t pack_left_shift_u8(
    uint8_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint8_t)((uint8_t)(value << shift) & mask);
}

static inline uint8_t pack_left_shift_u16(
    uint16_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint8_t)((uint8_t)(value << shift) & mask);
}

static inline uint8_t pack_left_shift_u32(
    uint32_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint8_t)((uint8_t)(value << shift) & mask);
}

static inline uint8_t pack_left_shift_u64(
    uint64_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint8_t)((uint8_t)(value << shift) & mask);
}

static inline uint8_t pack_right_shift_u16(
    uint16_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint8_t)((uint8_t)(value >> shift) & mask);
}

static inline uint8_t pack_right_shift_u32(
    uint32_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint8_t)((uint8_t)(value >> shift) & mask);
}

static inline uint8_t pack_right_shift_u64(
    uint64_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint8_t)((uint8_t)(value >> shift) & mask);
}

static inline uint16_t unpack_left_shift_u16(
    uint8_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint16_t)((uint16_t)(value & mask) << shift);
}

static inline uint32_t unpack_left_shift_u32(
    uint8_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint32_t)((uint32_t)(value & mask) << shift);
}

static inline uint64_t unpack_left_shift_u64(
    uint8_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint64_t)((uint64_t)(value & mask) << shift);
}

static inline uint8_t unpack_right_shift_u8(
    uint8_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint8_t)((uint8_t)(value & mask) >> shift);
}

static inline uint16_t unpack_right_shift_u16(
    uint8_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint16_t)((uint16_t)(value & mask) >> shift);
}

static inline uint32_t unpack_right_shift_u32(
    uint8_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint32_t)((uint32_t)(value & mask) >> shift);
}

static inline uint64_t unpack_right_shift_u64(
    uint8_t value,
    uint8_t shift,
    uint8_t mask)
{
    return (uint64_t)((uint64_t)(value & mask) >> shift);
}

static uint64_t cantools_unsigned_from_double(double value)
{
    if (value < 0) {
        return 0;
    }

    return (uint64_t)value;
}

int forcehil_can_command_pack(
    uint8_t *dst_p,
    const struct forcehil_can_command_t *src_p,
    size_t size)
{
    uint32_t force_cmd_n;

    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    dst_p[0] |= pack_left_shift_u8(src_p->mode, 0u, 0x0fu);
    dst_p[0] |= pack_left_shift_u8(src_p->clear_fault, 4u, 0x10u);
    dst_p[1] |= pack_left_shift_u8(src_p->seq, 0u, 0xffu);
    force_cmd_n = (uint32_t)src_p->force_cmd_n;
    dst_p[2] |= pack_left_shift_u32(force_cmd_n, 0u, 0xffu);
    dst_p[3] |= pack_right_shift_u32(force_cmd_n, 8u, 0xffu);
    dst_p[4] |= pack_right_shift_u32(force_cmd_n, 16u, 0xffu);
    dst_p[5] |= pack_right_shift_u32(force_cmd_n, 24u, 0xffu);
    dst_p[7] |= pack_left_shift_u8(src_p->crc, 0u, 0xffu);

    return (8);
}

int forcehil_can_command_unpack(
    struct forcehil_can_command_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    uint32_t force_cmd_n;

    if (size < 8u) {
        return (-EINVAL);
    }

    dst_p->mode = unpack_right_shift_u8(src_p[0], 0u, 0x0fu);
    dst_p->clear_fault = unpack_right_shift_u8(src_p[0], 4u, 0x10u);
    dst_p->seq = unpack_right_shift_u8(src_p[1], 0u, 0xffu);
    force_cmd_n = unpack_right_shift_u32(src_p[2], 0u, 0xffu);
    force_cmd_n |= unpack_left_shift_u32(src_p[3], 8u, 0xffu);
    force_cmd_n |= unpack_left_shift_u32(src_p[4], 16u, 0xffu);
    force_cmd_n |= unpack_left_shift_u32(src_p[5], 24u, 0xffu);
    dst_p->force_cmd_n = (int32_t)force_cmd_n;
    dst_p->crc = unpack_right_shift_u8(src_p[7], 0u, 0xffu);

    return (0);
}

int forcehil_can_command_init(struct forcehil_can_command_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_command_t));

    return 0;
}

uint8_t forcehil_can_command_mode_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_command_mode_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_command_mode_is_in_range(uint8_t value)
{
    return (value <= 15u);
}

bool forcehil_can_command_mode_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 15.0f));
}

uint8_t forcehil_can_command_clear_fault_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_command_clear_fault_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_command_clear_fault_is_in_range(uint8_t value)
{
    return (value <= 1u);
}

bool forcehil_can_command_clear_fault_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 1.0f));
}

uint8_t forcehil_can_command_seq_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_command_seq_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_command_seq_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_command_seq_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

int32_t forcehil_can_command_force_cmd_n_encode(float value)
{
    return (int32_t)(roundf(value / 1e-06f));
}

float forcehil_can_command_force_cmd_n_decode(int32_t value)
{
    return ((float)value * 1e-06f);
}

bool forcehil_can_command_force_cmd_n_is_in_range(int32_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_command_force_cmd_n_is_in_phys_range(float value)
{
    return ((value >= -2147.483648f) && (value <= 2147.483647f));
}

uint8_t forcehil_can_command_crc_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_command_crc_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_command_crc_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_command_crc_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

int forcehil_can_sensor_pack(
    uint8_t *dst_p,
    const struct forcehil_can_sensor_t *src_p,
    size_t size)
{
    uint64_t pos_m;

    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    dst_p[0] |= pack_left_shift_u16(src_p->tick, 0u, 0xffu);
    dst_p[1] |= pack_right_shift_u16(src_p->tick, 8u, 0xffu);
    pos_m = (uint64_t)src_p->pos_m;
    dst_p[2] |= pack_left_shift_u64(pos_m, 0u, 0xffu);
    dst_p[3] |= pack_right_shift_u64(pos_m, 8u, 0xffu);
    dst_p[4] |= pack_right_shift_u64(pos_m, 16u, 0xffu);
    dst_p[5] |= pack_right_shift_u64(pos_m, 24u, 0xffu);
    dst_p[6] |= pack_right_shift_u64(pos_m, 32u, 0xffu);
    dst_p[7] |= pack_left_shift_u8(src_p->crc, 0u, 0xffu);

    return (8);
}

int forcehil_can_sensor_unpack(
    struct forcehil_can_sensor_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    uint64_t pos_m;

    if (size < 8u) {
        return (-EINVAL);
    }

    dst_p->tick = unpack_right_shift_u16(src_p[0], 0u, 0xffu);
    dst_p->tick |= unpack_left_shift_u16(src_p[1], 8u, 0xffu);
    pos_m = unpack_right_shift_u64(src_p[2], 0u, 0xffu);
    pos_m |= unpack_left_shift_u64(src_p[3], 8u, 0xffu);
    pos_m |= unpack_left_shift_u64(src_p[4], 16u, 0xffu);
    pos_m |= unpack_left_shift_u64(src_p[5], 24u, 0xffu);
    pos_m |= unpack_left_shift_u64(src_p[6], 32u, 0xffu);

    if ((pos_m & (1ull << 39)) != 0ull) {
        pos_m |= 0xffffff0000000000ull;
    }

    dst_p->pos_m = (int64_t)pos_m;
    dst_p->crc = unpack_right_shift_u8(src_p[7], 0u, 0xffu);

    return (0);
}

int forcehil_can_sensor_init(struct forcehil_can_sensor_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_sensor_t));

    return 0;
}

uint16_t forcehil_can_sensor_tick_encode(float value)
{
    return (uint16_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_sensor_tick_decode(uint16_t value)
{
    return ((float)value);
}

bool forcehil_can_sensor_tick_is_in_range(uint16_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_sensor_tick_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 65535.0f));
}

int64_t forcehil_can_sensor_pos_m_encode(float value)
{
    return (int64_t)(roundf(value / 1e-11f));
}

float forcehil_can_sensor_pos_m_decode(int64_t value)
{
    return ((float)value * 1e-11f);
}

bool forcehil_can_sensor_pos_m_is_in_range(int64_t value)
{
    return ((value >= -549755813888ll) && (value <= 549755813887ll));
}

bool forcehil_can_sensor_pos_m_is_in_phys_range(float value)
{
    return ((value >= -5.49755813888f) && (value <= 5.49755813887f));
}

uint8_t forcehil_can_sensor_crc_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_sensor_crc_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_sensor_crc_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_sensor_crc_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

int forcehil_can_actuation_pack(
    uint8_t *dst_p,
    const struct forcehil_can_actuation_t *src_p,
    size_t size)
{
    uint32_t i_ref_a;

    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    dst_p[0] |= pack_left_shift_u16(src_p->tick, 0u, 0xffu);
    dst_p[1] |= pack_right_shift_u16(src_p->tick, 8u, 0xffu);
    i_ref_a = (uint32_t)src_p->i_ref_a;
    dst_p[2] |= pack_left_shift_u32(i_ref_a, 0u, 0xffu);
    dst_p[3] |= pack_right_shift_u32(i_ref_a, 8u, 0xffu);
    dst_p[4] |= pack_right_shift_u32(i_ref_a, 16u, 0xffu);
    dst_p[5] |= pack_right_shift_u32(i_ref_a, 24u, 0xffu);
    dst_p[6] |= pack_left_shift_u8(src_p->saturated, 0u, 0x01u);
    dst_p[6] |= pack_left_shift_u8(src_p->state, 4u, 0xf0u);
    dst_p[7] |= pack_left_shift_u8(src_p->crc, 0u, 0xffu);

    return (8);
}

int forcehil_can_actuation_unpack(
    struct forcehil_can_actuation_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    uint32_t i_ref_a;

    if (size < 8u) {
        return (-EINVAL);
    }

    dst_p->tick = unpack_right_shift_u16(src_p[0], 0u, 0xffu);
    dst_p->tick |= unpack_left_shift_u16(src_p[1], 8u, 0xffu);
    i_ref_a = unpack_right_shift_u32(src_p[2], 0u, 0xffu);
    i_ref_a |= unpack_left_shift_u32(src_p[3], 8u, 0xffu);
    i_ref_a |= unpack_left_shift_u32(src_p[4], 16u, 0xffu);
    i_ref_a |= unpack_left_shift_u32(src_p[5], 24u, 0xffu);
    dst_p->i_ref_a = (int32_t)i_ref_a;
    dst_p->saturated = unpack_right_shift_u8(src_p[6], 0u, 0x01u);
    dst_p->state = unpack_right_shift_u8(src_p[6], 4u, 0xf0u);
    dst_p->crc = unpack_right_shift_u8(src_p[7], 0u, 0xffu);

    return (0);
}

int forcehil_can_actuation_init(struct forcehil_can_actuation_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_actuation_t));

    return 0;
}

uint16_t forcehil_can_actuation_tick_encode(float value)
{
    return (uint16_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_actuation_tick_decode(uint16_t value)
{
    return ((float)value);
}

bool forcehil_can_actuation_tick_is_in_range(uint16_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_actuation_tick_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 65535.0f));
}

int32_t forcehil_can_actuation_i_ref_a_encode(float value)
{
    return (int32_t)(roundf(value / 1e-07f));
}

float forcehil_can_actuation_i_ref_a_decode(int32_t value)
{
    return ((float)value * 1e-07f);
}

bool forcehil_can_actuation_i_ref_a_is_in_range(int32_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_actuation_i_ref_a_is_in_phys_range(float value)
{
    return ((value >= -214.7483648f) && (value <= 214.7483647f));
}

uint8_t forcehil_can_actuation_saturated_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_actuation_saturated_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_actuation_saturated_is_in_range(uint8_t value)
{
    return (value <= 1u);
}

bool forcehil_can_actuation_saturated_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 1.0f));
}

uint8_t forcehil_can_actuation_state_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_actuation_state_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_actuation_state_is_in_range(uint8_t value)
{
    return (value <= 15u);
}

bool forcehil_can_actuation_state_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 15.0f));
}

uint8_t forcehil_can_actuation_crc_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_actuation_crc_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_actuation_crc_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_actuation_crc_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

int forcehil_can_status_pack(
    uint8_t *dst_p,
    const struct forcehil_can_status_t *src_p,
    size_t size)
{
    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    dst_p[0] |= pack_left_shift_u8(src_p->state, 0u, 0x0fu);
    dst_p[1] |= pack_left_shift_u8(src_p->fault_code, 0u, 0xffu);
    dst_p[2] |= pack_left_shift_u8(src_p->fw_major, 0u, 0xffu);
    dst_p[3] |= pack_left_shift_u8(src_p->fw_minor, 0u, 0xffu);
    dst_p[4] |= pack_left_shift_u8(src_p->fw_patch, 0u, 0xffu);
    dst_p[5] |= pack_left_shift_u8(src_p->heartbeat, 0u, 0xffu);
    dst_p[6] |= pack_left_shift_u16(src_p->tick_lo, 0u, 0xffu);
    dst_p[7] |= pack_right_shift_u16(src_p->tick_lo, 8u, 0xffu);

    return (8);
}

int forcehil_can_status_unpack(
    struct forcehil_can_status_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    if (size < 8u) {
        return (-EINVAL);
    }

    dst_p->state = unpack_right_shift_u8(src_p[0], 0u, 0x0fu);
    dst_p->fault_code = unpack_right_shift_u8(src_p[1], 0u, 0xffu);
    dst_p->fw_major = unpack_right_shift_u8(src_p[2], 0u, 0xffu);
    dst_p->fw_minor = unpack_right_shift_u8(src_p[3], 0u, 0xffu);
    dst_p->fw_patch = unpack_right_shift_u8(src_p[4], 0u, 0xffu);
    dst_p->heartbeat = unpack_right_shift_u8(src_p[5], 0u, 0xffu);
    dst_p->tick_lo = unpack_right_shift_u16(src_p[6], 0u, 0xffu);
    dst_p->tick_lo |= unpack_left_shift_u16(src_p[7], 8u, 0xffu);

    return (0);
}

int forcehil_can_status_init(struct forcehil_can_status_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_status_t));

    return 0;
}

uint8_t forcehil_can_status_state_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_state_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_status_state_is_in_range(uint8_t value)
{
    return (value <= 15u);
}

bool forcehil_can_status_state_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 15.0f));
}

uint8_t forcehil_can_status_fault_code_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_fault_code_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_status_fault_code_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_status_fault_code_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

uint8_t forcehil_can_status_fw_major_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_fw_major_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_status_fw_major_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_status_fw_major_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

uint8_t forcehil_can_status_fw_minor_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_fw_minor_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_status_fw_minor_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_status_fw_minor_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

uint8_t forcehil_can_status_fw_patch_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_fw_patch_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_status_fw_patch_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_status_fw_patch_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

uint8_t forcehil_can_status_heartbeat_encode(float value)
{
    return (uint8_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_heartbeat_decode(uint8_t value)
{
    return ((float)value);
}

bool forcehil_can_status_heartbeat_is_in_range(uint8_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_status_heartbeat_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 255.0f));
}

uint16_t forcehil_can_status_tick_lo_encode(float value)
{
    return (uint16_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_tick_lo_decode(uint16_t value)
{
    return ((float)value);
}

bool forcehil_can_status_tick_lo_is_in_range(uint16_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_status_tick_lo_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 65535.0f));
}

int forcehil_can_status_counters_pack(
    uint8_t *dst_p,
    const struct forcehil_can_status_counters_t *src_p,
    size_t size)
{
    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    dst_p[0] |= pack_left_shift_u32(src_p->late, 0u, 0xffu);
    dst_p[1] |= pack_right_shift_u32(src_p->late, 8u, 0xffu);
    dst_p[2] |= pack_right_shift_u32(src_p->late, 16u, 0x0fu);
    dst_p[2] |= pack_left_shift_u32(src_p->missing, 4u, 0xf0u);
    dst_p[3] |= pack_right_shift_u32(src_p->missing, 4u, 0xffu);
    dst_p[4] |= pack_right_shift_u32(src_p->missing, 12u, 0xffu);
    dst_p[5] |= pack_left_shift_u32(src_p->malformed, 0u, 0xffu);
    dst_p[6] |= pack_right_shift_u32(src_p->malformed, 8u, 0xffu);
    dst_p[7] |= pack_right_shift_u32(src_p->malformed, 16u, 0x0fu);

    return (8);
}

int forcehil_can_status_counters_unpack(
    struct forcehil_can_status_counters_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    if (size < 8u) {
        return (-EINVAL);
    }

    dst_p->late = unpack_right_shift_u32(src_p[0], 0u, 0xffu);
    dst_p->late |= unpack_left_shift_u32(src_p[1], 8u, 0xffu);
    dst_p->late |= unpack_left_shift_u32(src_p[2], 16u, 0x0fu);
    dst_p->missing = unpack_right_shift_u32(src_p[2], 4u, 0xf0u);
    dst_p->missing |= unpack_left_shift_u32(src_p[3], 4u, 0xffu);
    dst_p->missing |= unpack_left_shift_u32(src_p[4], 12u, 0xffu);
    dst_p->malformed = unpack_right_shift_u32(src_p[5], 0u, 0xffu);
    dst_p->malformed |= unpack_left_shift_u32(src_p[6], 8u, 0xffu);
    dst_p->malformed |= unpack_left_shift_u32(src_p[7], 16u, 0x0fu);

    return (0);
}

int forcehil_can_status_counters_init(struct forcehil_can_status_counters_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_status_counters_t));

    return 0;
}

uint32_t forcehil_can_status_counters_late_encode(float value)
{
    return (uint32_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_counters_late_decode(uint32_t value)
{
    return ((float)value);
}

bool forcehil_can_status_counters_late_is_in_range(uint32_t value)
{
    return (value <= 1048575u);
}

bool forcehil_can_status_counters_late_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 1048575.0f));
}

uint32_t forcehil_can_status_counters_missing_encode(float value)
{
    return (uint32_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_counters_missing_decode(uint32_t value)
{
    return ((float)value);
}

bool forcehil_can_status_counters_missing_is_in_range(uint32_t value)
{
    return (value <= 1048575u);
}

bool forcehil_can_status_counters_missing_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 1048575.0f));
}

uint32_t forcehil_can_status_counters_malformed_encode(float value)
{
    return (uint32_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_status_counters_malformed_decode(uint32_t value)
{
    return ((float)value);
}

bool forcehil_can_status_counters_malformed_is_in_range(uint32_t value)
{
    return (value <= 1048575u);
}

bool forcehil_can_status_counters_malformed_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 1048575.0f));
}

int forcehil_can_telemetry_force_pack(
    uint8_t *dst_p,
    const struct forcehil_can_telemetry_force_t *src_p,
    size_t size)
{
    uint32_t dist_hat_n;
    uint32_t force_hat_n;

    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    dst_p[0] |= pack_left_shift_u16(src_p->tick_lo, 0u, 0xffu);
    dst_p[1] |= pack_right_shift_u16(src_p->tick_lo, 8u, 0xffu);
    force_hat_n = (uint32_t)src_p->force_hat_n;
    dst_p[2] |= pack_left_shift_u32(force_hat_n, 0u, 0xffu);
    dst_p[3] |= pack_right_shift_u32(force_hat_n, 8u, 0xffu);
    dst_p[4] |= pack_right_shift_u32(force_hat_n, 16u, 0xffu);
    dist_hat_n = (uint32_t)src_p->dist_hat_n;
    dst_p[5] |= pack_left_shift_u32(dist_hat_n, 0u, 0xffu);
    dst_p[6] |= pack_right_shift_u32(dist_hat_n, 8u, 0xffu);
    dst_p[7] |= pack_right_shift_u32(dist_hat_n, 16u, 0xffu);

    return (8);
}

int forcehil_can_telemetry_force_unpack(
    struct forcehil_can_telemetry_force_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    uint32_t dist_hat_n;
    uint32_t force_hat_n;

    if (size < 8u) {
        return (-EINVAL);
    }

    dst_p->tick_lo = unpack_right_shift_u16(src_p[0], 0u, 0xffu);
    dst_p->tick_lo |= unpack_left_shift_u16(src_p[1], 8u, 0xffu);
    force_hat_n = unpack_right_shift_u32(src_p[2], 0u, 0xffu);
    force_hat_n |= unpack_left_shift_u32(src_p[3], 8u, 0xffu);
    force_hat_n |= unpack_left_shift_u32(src_p[4], 16u, 0xffu);

    if ((force_hat_n & (1u << 23)) != 0u) {
        force_hat_n |= 0xff000000u;
    }

    dst_p->force_hat_n = (int32_t)force_hat_n;
    dist_hat_n = unpack_right_shift_u32(src_p[5], 0u, 0xffu);
    dist_hat_n |= unpack_left_shift_u32(src_p[6], 8u, 0xffu);
    dist_hat_n |= unpack_left_shift_u32(src_p[7], 16u, 0xffu);

    if ((dist_hat_n & (1u << 23)) != 0u) {
        dist_hat_n |= 0xff000000u;
    }

    dst_p->dist_hat_n = (int32_t)dist_hat_n;

    return (0);
}

int forcehil_can_telemetry_force_init(struct forcehil_can_telemetry_force_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_telemetry_force_t));

    return 0;
}

uint16_t forcehil_can_telemetry_force_tick_lo_encode(float value)
{
    return (uint16_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_telemetry_force_tick_lo_decode(uint16_t value)
{
    return ((float)value);
}

bool forcehil_can_telemetry_force_tick_lo_is_in_range(uint16_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_telemetry_force_tick_lo_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 65535.0f));
}

int32_t forcehil_can_telemetry_force_force_hat_n_encode(float value)
{
    return (int32_t)(roundf(value / 1e-05f));
}

float forcehil_can_telemetry_force_force_hat_n_decode(int32_t value)
{
    return ((float)value * 1e-05f);
}

bool forcehil_can_telemetry_force_force_hat_n_is_in_range(int32_t value)
{
    return ((value >= -8388608) && (value <= 8388607));
}

bool forcehil_can_telemetry_force_force_hat_n_is_in_phys_range(float value)
{
    return ((value >= -83.88608f) && (value <= 83.88607f));
}

int32_t forcehil_can_telemetry_force_dist_hat_n_encode(float value)
{
    return (int32_t)(roundf(value / 0.0001f));
}

float forcehil_can_telemetry_force_dist_hat_n_decode(int32_t value)
{
    return ((float)value * 0.0001f);
}

bool forcehil_can_telemetry_force_dist_hat_n_is_in_range(int32_t value)
{
    return ((value >= -8388608) && (value <= 8388607));
}

bool forcehil_can_telemetry_force_dist_hat_n_is_in_phys_range(float value)
{
    return ((value >= -838.8608f) && (value <= 838.8607f));
}

int forcehil_can_telemetry_ctrl_pack(
    uint8_t *dst_p,
    const struct forcehil_can_telemetry_ctrl_t *src_p,
    size_t size)
{
    uint32_t acc_ref_m_per_s2;

    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    dst_p[0] |= pack_left_shift_u16(src_p->tick_lo, 0u, 0xffu);
    dst_p[1] |= pack_right_shift_u16(src_p->tick_lo, 8u, 0xffu);
    acc_ref_m_per_s2 = (uint32_t)src_p->acc_ref_m_per_s2;
    dst_p[2] |= pack_left_shift_u32(acc_ref_m_per_s2, 0u, 0xffu);
    dst_p[3] |= pack_right_shift_u32(acc_ref_m_per_s2, 8u, 0xffu);
    dst_p[4] |= pack_right_shift_u32(acc_ref_m_per_s2, 16u, 0xffu);
    dst_p[5] |= pack_right_shift_u32(acc_ref_m_per_s2, 24u, 0xffu);
    dst_p[6] |= pack_left_shift_u16(src_p->exec_time_us, 0u, 0xffu);
    dst_p[7] |= pack_right_shift_u16(src_p->exec_time_us, 8u, 0xffu);

    return (8);
}

int forcehil_can_telemetry_ctrl_unpack(
    struct forcehil_can_telemetry_ctrl_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    uint32_t acc_ref_m_per_s2;

    if (size < 8u) {
        return (-EINVAL);
    }

    dst_p->tick_lo = unpack_right_shift_u16(src_p[0], 0u, 0xffu);
    dst_p->tick_lo |= unpack_left_shift_u16(src_p[1], 8u, 0xffu);
    acc_ref_m_per_s2 = unpack_right_shift_u32(src_p[2], 0u, 0xffu);
    acc_ref_m_per_s2 |= unpack_left_shift_u32(src_p[3], 8u, 0xffu);
    acc_ref_m_per_s2 |= unpack_left_shift_u32(src_p[4], 16u, 0xffu);
    acc_ref_m_per_s2 |= unpack_left_shift_u32(src_p[5], 24u, 0xffu);
    dst_p->acc_ref_m_per_s2 = (int32_t)acc_ref_m_per_s2;
    dst_p->exec_time_us = unpack_right_shift_u16(src_p[6], 0u, 0xffu);
    dst_p->exec_time_us |= unpack_left_shift_u16(src_p[7], 8u, 0xffu);

    return (0);
}

int forcehil_can_telemetry_ctrl_init(struct forcehil_can_telemetry_ctrl_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_telemetry_ctrl_t));

    return 0;
}

uint16_t forcehil_can_telemetry_ctrl_tick_lo_encode(float value)
{
    return (uint16_t)(cantools_unsigned_from_double(roundf(value)));
}

float forcehil_can_telemetry_ctrl_tick_lo_decode(uint16_t value)
{
    return ((float)value);
}

bool forcehil_can_telemetry_ctrl_tick_lo_is_in_range(uint16_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_telemetry_ctrl_tick_lo_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 65535.0f));
}

int32_t forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_encode(float value)
{
    return (int32_t)(roundf(value / 1e-05f));
}

float forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_decode(int32_t value)
{
    return ((float)value * 1e-05f);
}

bool forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_is_in_range(int32_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_telemetry_ctrl_acc_ref_m_per_s2_is_in_phys_range(float value)
{
    return ((value >= -21474.83648f) && (value <= 21474.83647f));
}

uint16_t forcehil_can_telemetry_ctrl_exec_time_us_encode(float value)
{
    return (uint16_t)(cantools_unsigned_from_double(roundf(value / 0.01f)));
}

float forcehil_can_telemetry_ctrl_exec_time_us_decode(uint16_t value)
{
    return ((float)value * 0.01f);
}

bool forcehil_can_telemetry_ctrl_exec_time_us_is_in_range(uint16_t value)
{
    (void)value;

    return (true);
}

bool forcehil_can_telemetry_ctrl_exec_time_us_is_in_phys_range(float value)
{
    return ((value >= 0.0f) && (value <= 655.35f));
}

int forcehil_can_uds_request_pack(
    uint8_t *dst_p,
    const struct forcehil_can_uds_request_t *src_p,
    size_t size)
{
    (void)src_p;

    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    return (8);
}

int forcehil_can_uds_request_unpack(
    struct forcehil_can_uds_request_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    (void)dst_p;
    (void)src_p;

    if (size < 8u) {
        return (-EINVAL);
    }

    return (0);
}

int forcehil_can_uds_request_init(struct forcehil_can_uds_request_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_uds_request_t));

    return 0;
}

int forcehil_can_uds_response_pack(
    uint8_t *dst_p,
    const struct forcehil_can_uds_response_t *src_p,
    size_t size)
{
    (void)src_p;

    if (size < 8u) {
        return (-EINVAL);
    }

    memset(&dst_p[0], 0, 8);

    return (8);
}

int forcehil_can_uds_response_unpack(
    struct forcehil_can_uds_response_t *dst_p,
    const uint8_t *src_p,
    size_t size)
{
    (void)dst_p;
    (void)src_p;

    if (size < 8u) {
        return (-EINVAL);
    }

    return (0);
}

int forcehil_can_uds_response_init(struct forcehil_can_uds_response_t *msg_p)
{
    if (msg_p == NULL) return -1;

    memset(msg_p, 0, sizeof(struct forcehil_can_uds_response_t));

    return 0;
}
