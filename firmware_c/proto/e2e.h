/*
 * forcehil proto: E2E protection of the control frames (protocols/e2e.toml), in the manner
 * of AUTOSAR E2E Profiles 1 and 11: CRC-8/SAE-J1850 over the data id (the frame's own
 * identifier, low byte then high byte) and the data bytes other than the CRC's. The alive
 * counters (SENSOR/ACTUATION tick, COMMAND seq) are checked by their receivers.
 */
#ifndef FH_E2E_H
#define FH_E2E_H

#include <stddef.h>
#include <stdint.h>

#include "e2e_params.h"

/** CRC-8/SAE-J1850 of len bytes (init and final XOR applied); data may be NULL if len 0. */
uint8_t e2e_crc8(const uint8_t *data, size_t len);

/** The CRC a frame with this identifier carries: data[0..7] without data[crc_byte]. */
uint8_t e2e_frame_crc(uint32_t id, const uint8_t data[8], unsigned crc_byte);

#endif
