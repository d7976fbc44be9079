/*
 * libFuzzer: the drive's frame path (drive_on_frame, drive_poll) with arbitrary
 * identifiers, lengths (also > 8), contents and clock steps, from IDLE or ENABLED.
 * Input: byte 0 picks the start (bit 0: enable first), then records of
 * [id_lo, id_hi | dlc << 3, dt_us, flags, data x 8]: 12 bytes each. flags bit 0: set the
 * E2E CRC of an 8-byte protected frame as its sender would (else a random frame passes
 * the CRC one time in 256, and the state machine behind it is seldom reached); bit 1:
 * a COMMAND's seq is the last one taken + 1 (so the counter check passes too).
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "can_fake.h"
#include "drive.h"
#include "e2e.h"
#include "fh_err.h"
#include "frames.h"

#define NODE 1u
#define REC_LEN 12u

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct can_fake fake;
    static struct clock_fake clk;
    static struct drive drv;
    struct hal_can can;
    struct hal_clock hc;
    if (size < 1u) {
        return 0;
    }
    can_fake_init(&fake, &can);
    clock_fake_init(&clk, &hc, 1000000000ull);
    struct drive_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.node_id = NODE;
    params_defaults(&cfg.params);
    if (drive_init(&drv, &cfg, &can, &hc) != FH_OK || drive_start(&drv, clk.now_ns) != FH_OK) {
        __builtin_trap();
    }
    if (data[0] & 1u) {
        struct fh_can_frame f;
        const struct frames_command c = { .mode = FRAMES_MODE_FORCE, .force_cmd_n = 0.1f };
        (void)frames_pack_command(&f, NODE, &c);
        (void)drive_on_frame(&drv, f.id, f.data, f.dlc, clk.now_ns);
    }
    for (size_t i = 1; i + REC_LEN <= size; i += REC_LEN) {
        const uint8_t *r = data + i;
        /* most records hit this node's COMMAND/SENSOR ids, the rest anything */
        uint32_t id = (uint32_t)r[0] | ((uint32_t)(r[1] & 0x07u) << 8);
        if ((r[0] & 0xc0u) != 0xc0u) {
            id = (r[0] & 1u) ? 0x021u : 0x011u;
        }
        const uint8_t dlc = (uint8_t)(r[1] >> 3);   /* 0..31: also invalid lengths */
        clk.now_ns += (uint64_t)r[2] * 1000u;
        uint8_t payload[8];
        memcpy(payload, r + 4, sizeof payload);
        if ((r[3] & 2u) && id == 0x011u) {
            payload[1] = (uint8_t)(drv.last_seq + 1u);   /* COMMAND.seq: byte 1 */
        }
        if ((r[3] & 1u) && dlc == 8u && (id == 0x011u || id == 0x021u)) {
            const unsigned cb = id == 0x011u ? E2E_COMMAND_CRC_BYTE : E2E_SENSOR_CRC_BYTE;
            payload[cb] = e2e_frame_crc(id, payload, cb);
        }
        (void)drive_on_frame(&drv, id, payload, dlc, clk.now_ns);
        (void)drive_poll(&drv, clk.now_ns);
        /* the invariant that matters: outside ENABLED the current reference is 0 */
        if (drv.state != FRAMES_STATE_ENABLED && drv.i_ref_a != 0.0f) {
            __builtin_trap();
        }
    }
    return 0;
}
