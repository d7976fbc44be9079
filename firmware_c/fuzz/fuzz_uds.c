/*
 * libFuzzer: the UDS request handler behind its ISO-TP link, as the drive runs it
 * (boot_uds_ops without flash, the drive's DID hooks). Input: requests of
 * [len, dt_ms, bytes x len]; each is sent as a single frame or first + consecutive
 * frames, then the server is polled, so every service and length path is reachable.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "boot_uds.h"
#include "can_fake.h"
#include "drive.h"
#include "fh_err.h"
#include "forcehil_can.h"

#define NODE 1u

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static struct drive drv;

static uint8_t app_session_check(void *ctx, uint8_t session)
{
    return drive_uds_session_check(ctx, session);
}

static uint8_t app_read_did(void *ctx, uint16_t did, uint8_t *out, uint16_t cap, uint16_t *len)
{
    return drive_uds_read_did(ctx, did, out, cap, len);
}

static uint8_t app_write_did(void *ctx, uint16_t did, const uint8_t *d, uint16_t len)
{
    return drive_uds_write_did(ctx, did, d, len);
}

static uint8_t app_make_seed(void *ctx, uint8_t seed[UDS_SEED_LEN])
{
    (void)ctx;
    for (unsigned i = 0; i < UDS_SEED_LEN; i++) {
        seed[i] = (uint8_t)(0x11u * (i + 1u));
    }
    return 0;
}

static uint8_t app_compute_key(void *ctx, const uint8_t seed[UDS_SEED_LEN], uint8_t key[UDS_KEY_LEN])
{
    (void)ctx;
    for (unsigned i = 0; i < UDS_KEY_LEN; i++) {
        key[i] = (uint8_t)(seed[i % UDS_SEED_LEN] ^ 0x5au);
    }
    return 0;
}

static void feed(struct uds_server *s, uint32_t id, const uint8_t *req, uint16_t len,
                 uint64_t now_ns)
{
    struct fh_can_frame f = { .id = id, .dlc = 8 };
    memset(f.data, 0xcc, sizeof f.data);
    if (len <= 7u) {
        f.data[0] = (uint8_t)len;
        memcpy(f.data + 1, req, len);
        (void)uds_server_on_frame(s, &f, now_ns);
        /* the same single frame as a functional request */
        f.id = UDS_FUNCTIONAL_REQUEST;
        (void)uds_server_on_functional(s, &f, now_ns);
        return;
    }
    f.data[0] = (uint8_t)(0x10u | (len >> 8));
    f.data[1] = (uint8_t)len;
    memcpy(f.data + 2, req, 6);
    (void)uds_server_on_frame(s, &f, now_ns);
    uint8_t sn = 1;
    for (uint16_t off = 6; off < len; off = (uint16_t)(off + 7u)) {
        const uint16_t n = (uint16_t)(len - off < 7u ? len - off : 7u);
        memset(f.data, 0xcc, sizeof f.data);
        f.data[0] = (uint8_t)(0x20u | (sn & 0x0fu));
        memcpy(f.data + 1, req + off, n);
        (void)uds_server_on_frame(s, &f, now_ns);
        sn++;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static struct can_fake fake;
    static struct clock_fake clk;
    static struct boot_uds bu;
    static struct uds_server uds;
    struct hal_can can;
    struct hal_clock hc;
    can_fake_init(&fake, &can);
    clock_fake_init(&clk, &hc, 1000000000ull);
    struct drive_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.node_id = NODE;
    params_defaults(&cfg.params);
    if (drive_init(&drv, &cfg, &can, &hc) != FH_OK) {
        __builtin_trap();
    }
    const struct boot_uds_app app = {
        .session_check = app_session_check, .read_did = app_read_did,
        .write_did = app_write_did, .make_seed = app_make_seed, .compute_key = app_compute_key,
        .ctx = &drv,
    };
    boot_uds_init(&bu, NULL, &app, BOOT_SLOT_NONE, false, 1, 0, 0);
    const uint32_t req_id = FORCEHIL_CAN_UDS_REQUEST_FRAME_ID - 1u + NODE;
    const struct isotp_config link = {
        .rx_id = req_id, .tx_id = FORCEHIL_CAN_UDS_RESPONSE_FRAME_ID - 1u + NODE,
        .padding = 0xcc, .block_size = 0u, .st_min = 0u,
    };
    if (uds_server_init(&uds, &link, &can, &boot_uds_ops, &bu, clk.now_ns) != FH_OK) {
        __builtin_trap();
    }
    drive_attach_uds(&drv, &uds);
    (void)drive_start(&drv, clk.now_ns);
    size_t i = 0;
    while (i + 2u <= size) {
        const uint16_t len = data[i];
        clk.now_ns += (uint64_t)data[i + 1] * 1000000u;
        i += 2u;
        if (len == 0u || i + len > size) {
            break;
        }
        feed(&uds, req_id, data + i, len, clk.now_ns);
        i += len;
        for (int p = 0; p < 4; p++) {
            clk.now_ns += 1000000u;
            (void)drive_poll(&drv, clk.now_ns);
        }
    }
    return 0;
}
