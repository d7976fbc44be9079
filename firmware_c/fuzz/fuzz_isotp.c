/*
 * libFuzzer: the ISO-TP receiver (and the sender's flow-control handling): arbitrary
 * frames on the link's rx id, clock steps (timeouts), sends started mid-transfer.
 * Records of [flags, dlc, dt_ms, data x 8]: 11 bytes each; flags bit 0: frame on a
 * foreign id, bit 1: start a send of dlc * 97 bytes first, bit 2: release a message.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "can_fake.h"
#include "fh_err.h"
#include "isotp.h"

#define REC_LEN 11u
#define RX_ID 0x701u
#define TX_ID 0x781u

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct can_fake fake;
    static struct isotp_link link;
    static uint8_t rx_buf[ISOTP_MAX_LEN];
    static uint8_t tx_buf[ISOTP_MAX_LEN];
    static uint8_t payload[ISOTP_MAX_LEN];
    struct hal_can can;
    can_fake_init(&fake, &can);
    const struct isotp_config cfg = { .rx_id = RX_ID, .tx_id = TX_ID, .padding = 0xcc,
                                      .block_size = 4, .st_min = 0 };
    /* a small rx buffer on odd sizes: the length checks against capacity matter */
    const uint16_t rx_cap = (size & 1u) ? 64u : (uint16_t)sizeof rx_buf;
    if (isotp_init(&link, &cfg, &can, rx_buf, rx_cap, tx_buf, sizeof tx_buf) != FH_OK) {
        __builtin_trap();
    }
    uint64_t now_ns = 0;
    for (size_t i = 0; i + REC_LEN <= size; i += REC_LEN) {
        const uint8_t *r = data + i;
        const uint8_t dlc = (uint8_t)(r[1] & 0x0fu);
        now_ns += (uint64_t)r[2] * 1000000u;
        if (r[0] & 2u) {
            const uint16_t len = (uint16_t)(dlc * 97u);
            memset(payload, r[3], sizeof payload);
            (void)isotp_send(&link, payload, len, now_ns);
        }
        struct fh_can_frame f = { .id = (r[0] & 1u) ? TX_ID : RX_ID, .dlc = dlc > 8u ? 8u : dlc };
        memcpy(f.data, r + 3, 8);
        (void)isotp_on_frame(&link, &f, now_ns);
        (void)isotp_poll(&link, now_ns);
        uint16_t len = 0;
        const uint8_t *msg = isotp_rx_message(&link, &len);
        if (msg != NULL) {
            if (len == 0u || len > rx_cap) {
                __builtin_trap();
            }
            volatile uint8_t sink = msg[len - 1u];   /* the whole message must be readable */
            (void)sink;
            if (r[0] & 4u) {
                isotp_rx_release(&link);
            }
        }
    }
    return 0;
}
