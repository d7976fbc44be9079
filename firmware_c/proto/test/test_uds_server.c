/* UDS server: every wrong order, length, range, counter and key gets its ISO 14229 NRC.
 * A mock application (ops), a mock transport (port/fake CAN, our ISO-TP as the tester)
 * and simulated time. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "can_fake.h"
#include "fh_test.h"
#include "uds_server.h"

#define REQ_ID 0x701u
#define RESP_ID 0x781u
#define MS 1000000ull

static struct can_fake srv_fake, cli_fake;
static struct hal_can srv_can, cli_can;
static struct uds_server srv;
static struct isotp_link cli;
static uint8_t cli_rx[FH_UDS_BLOCK_LEN + 1], cli_tx[FH_UDS_BLOCK_LEN + 1];
static uint64_t now_ns = 1000 * MS;

/* mock application */
static uint8_t stored_attempts;
static uint32_t writes, written_bytes;
static int pending_polls, resets;
static uint8_t session_refuse;

static uint8_t m_session_check(void *c, uint8_t s) { (void)c; return s == session_refuse ? UDS_NRC_CONDITIONS_NOT_CORRECT : 0; }
static uint8_t m_read(void *c, uint16_t did, uint8_t *o, uint16_t cap, uint16_t *len)
{
    (void)c;
    if (did != 0x1234u) return UDS_NRC_REQUEST_OUT_OF_RANGE;
    if (cap < 2u) return UDS_NRC_RESPONSE_TOO_LONG;
    o[0] = 0xAB; o[1] = 0xCD; *len = 2;
    return 0;
}
static uint8_t m_write(void *c, uint16_t did, const uint8_t *d, uint16_t len)
{
    (void)c; (void)d;
    if (did != 0x1234u) return UDS_NRC_REQUEST_OUT_OF_RANGE;
    return len == 2u ? 0 : UDS_NRC_INCORRECT_MESSAGE_LENGTH_OR_INVALID_FORMAT;
}
static uint8_t m_seed(void *c, uint8_t *s) { (void)c; for (unsigned i = 0; i < UDS_SEED_LEN; i++) s[i] = (uint8_t)(i + 1); return 0; }
static uint8_t m_key(void *c, const uint8_t *s, uint8_t *k) { (void)c; for (unsigned i = 0; i < UDS_KEY_LEN; i++) k[i] = (uint8_t)(s[i] ^ 0xA5u); return 0; }
static uint8_t m_load(void *c) { (void)c; return stored_attempts; }
static void m_store(void *c, uint8_t n) { (void)c; stored_attempts = n; }
static uint8_t m_rstart(void *c, uint16_t rid, const uint8_t *o, uint16_t ol, uint8_t *out, uint16_t cap, uint16_t *len)
{
    (void)c; (void)o; (void)ol; (void)out; (void)cap; (void)len;
    if (rid != 0xFF00u) return UDS_NRC_REQUEST_OUT_OF_RANGE;
    pending_polls = 0;
    return UDS_NRC_RESPONSE_PENDING;
}
static uint8_t m_poll(void *c, uint8_t *out, uint16_t cap, uint16_t *len)
{
    (void)c; (void)cap;
    if (++pending_polls < 5) return UDS_NRC_RESPONSE_PENDING;
    out[0] = 0; *len = 1;
    return 0;
}
static uint8_t m_rresults(void *c, uint16_t rid, uint8_t *out, uint16_t cap, uint16_t *len)
{
    (void)c; (void)cap;
    if (rid != 0xFF00u) return UDS_NRC_REQUEST_OUT_OF_RANGE;
    out[0] = 0x5A; *len = 1;
    return 0;
}
static uint8_t m_dstart(void *c, uint32_t a, uint32_t size) { (void)c; return (a == 0u && size <= 100000u) ? 0 : UDS_NRC_REQUEST_OUT_OF_RANGE; }
static uint8_t m_dwrite(void *c, uint32_t off, const uint8_t *d, uint16_t len) { (void)c; (void)off; (void)d; writes++; written_bytes += len; return 0; }
static uint8_t m_dexit(void *c) { (void)c; return 0; }
static void m_reset(void *c, uint8_t t) { (void)c; (void)t; resets++; }

static const struct uds_server_ops ops = {
    .session_check = m_session_check, .read_did = m_read, .write_did = m_write,
    .make_seed = m_seed, .compute_key = m_key, .load_attempts = m_load, .store_attempts = m_store,
    .routine_start = m_rstart, .routine_results = m_rresults, .pending_poll = m_poll, .download_start = m_dstart,
    .download_write = m_dwrite, .download_exit = m_dexit, .reset = m_reset,
};

static void server_boot(void)
{
    const struct isotp_config lc = { .rx_id = REQ_ID, .tx_id = RESP_ID, .padding = 0xCC,
                                     .block_size = 8, .st_min = 0 };
    CHECK_EQ_INT(uds_server_init(&srv, &lc, &srv_can, &ops, NULL, now_ns), 0);
}

static void setup(void)
{
    can_fake_init(&srv_fake, &srv_can);
    can_fake_init(&cli_fake, &cli_can);
    const struct isotp_config cc = { .rx_id = RESP_ID, .tx_id = REQ_ID, .padding = 0xCC,
                                     .block_size = 0, .st_min = 0 };
    CHECK_EQ_INT(isotp_init(&cli, &cc, &cli_can, cli_rx, sizeof cli_rx, cli_tx, sizeof cli_tx), 0);
    stored_attempts = 0;
    server_boot();
}

/* Move frames both ways until quiet. */
static void pump(void)
{
    for (int round = 0; round < 10000; round++) {
        struct fh_can_frame f;
        int moved = 0;
        while (can_fake_take(&cli_fake, &f) == 0) {
            CHECK_EQ_INT(f.dlc, 8);
            (void)uds_server_on_frame(&srv, &f, now_ns);
            moved = 1;
        }
        while (can_fake_take(&srv_fake, &f) == 0) {
            CHECK_EQ_INT(f.dlc, 8);   /* classic frames, padded */
            (void)isotp_on_frame(&cli, &f, now_ns);
            moved = 1;
        }
        (void)uds_server_poll(&srv, now_ns);
        (void)isotp_poll(&cli, now_ns);
        if (!moved && !srv.pending && can_fake_pending(&srv_fake) == 0 &&
            can_fake_pending(&cli_fake) == 0) {
            return;
        }
    }
}

/* Move the frames, then the response's length (0: none); resp gets it. */
static uint16_t response(uint8_t *resp)
{
    pump();
    uint16_t len = 0;
    const uint8_t *m = isotp_rx_message(&cli, &len);
    if (m == NULL) {
        return 0;
    }
    memcpy(resp, m, len);
    isotp_rx_release(&cli);
    return len;
}

/* Send a request, return the response length (0: none); resp gets it. */
static uint16_t req(const uint8_t *r, uint16_t n, uint8_t *resp)
{
    CHECK_EQ_INT(isotp_send(&cli, r, n, now_ns), 0);
    return response(resp);
}

/* Expect a negative response with this NRC. */
#define NRC(nrc, ...)                                                                 \
    do {                                                                              \
        const uint8_t r_[] = { __VA_ARGS__ };                                         \
        uint8_t o_[UDS_BUF_LEN];                                                      \
        const uint16_t n_ = req(r_, sizeof r_, o_);                                   \
        CHECK_EQ_INT(n_, 3);                                                          \
        CHECK_EQ_INT(o_[0], 0x7F);                                                    \
        CHECK_EQ_INT(o_[1], r_[0]);                                                   \
        CHECK_EQ_INT(o_[2], nrc);                                                     \
    } while (0)

#define POS(...)                                                                      \
    do {                                                                              \
        const uint8_t r_[] = { __VA_ARGS__ };                                         \
        uint8_t o_[UDS_BUF_LEN];                                                      \
        const uint16_t n_ = req(r_, sizeof r_, o_);                                   \
        CHECK(n_ >= 1);                                                               \
        CHECK_EQ_INT(o_[0], r_[0] + 0x40);                                            \
    } while (0)

static void unlock(void)
{
    uint8_t o[64];
    const uint8_t s[] = { 0x27, 0x01 };
    CHECK_EQ_INT(req(s, sizeof s, o), 2 + UDS_SEED_LEN);
    uint8_t k[2 + UDS_KEY_LEN] = { 0x27, 0x02 };
    m_key(NULL, &o[2], &k[2]);
    CHECK_EQ_INT(req(k, sizeof k, o), 2);
    CHECK_EQ_INT(o[0], 0x67);
}

static void test_sessions_and_lengths(void)
{
    setup();
    NRC(0x11, 0x85, 0x01);                  /* unknown service */
    NRC(0x13, 0x10);                        /* DSC without sub-function */
    NRC(0x13, 0x10, 0x03, 0x00);
    NRC(0x12, 0x10, 0x05);
    NRC(0x7F, 0x2E, 0x12, 0x34, 0x00, 0x01); /* WDBI in the default session */
    NRC(0x7F, 0x34, 0x00, 0x44, 0, 0, 0, 0, 0, 0, 0, 16);
    NRC(0x7F, 0x36, 0x01, 0xAA);
    NRC(0x7F, 0x31, 0x01, 0xFF, 0x00);
    NRC(0x7F, 0x27, 0x01);                  /* SecurityAccess in default */
    NRC(0x13, 0x22, 0x12);                  /* odd DID bytes */
    NRC(0x31, 0x22, 0x99, 0x99);            /* unknown DID */
    uint8_t o[64];
    const uint8_t rd[] = { 0x22, 0xF1, 0x86, 0x12, 0x34 };
    CHECK_EQ_INT(req(rd, sizeof rd, o), 1 + 3 + 4);
    CHECK_EQ_INT(o[3], UDS_SESSION_DEFAULT);
    CHECK_EQ_INT(o[6], 0xAB);
    session_refuse = UDS_SESSION_PROGRAMMING;
    NRC(0x22, 0x10, 0x02);                  /* the application refuses (e.g. ENABLED) */
    session_refuse = 0;
    POS(0x10, 0x03);
    NRC(0x13, 0x2E, 0x12, 0x34, 0x01);       /* WDBI: the app's length check */
    NRC(0x31, 0x2E, 0x55, 0x55, 0x00, 0x01); /* unknown DID */
    POS(0x2E, 0x12, 0x34, 0x00, 0x01);
    NRC(0x12, 0x3E, 0x01);
    NRC(0x13, 0x3E);
    /* suppressPosRspMsgIndicationBit: no response */
    const uint8_t tp[] = { 0x3E, 0x80 };
    CHECK_EQ_INT(req(tp, sizeof tp, o), 0);
    /* S3: 4.9 s with TesterPresent stays; 5 s of silence ends the session */
    now_ns += 4900 * MS;
    POS(0x3E, 0x00);
    now_ns += 4900 * MS;
    pump();
    POS(0x2E, 0x12, 0x34, 0x00, 0x01);
    now_ns += 5000 * MS;
    pump();
    NRC(0x7F, 0x2E, 0x12, 0x34, 0x00, 0x01);
}

/* One frame to the server, then its poll; the flow control it answered the frame before
 * with is dropped (the test sends the consecutive frames itself). */
static void to_server(const uint8_t *d)
{
    struct fh_can_frame f;
    while (can_fake_take(&srv_fake, &f) == 0) {
        CHECK_EQ_INT(f.data[0] >> 4, 3);
    }
    f = (struct fh_can_frame){ .id = REQ_ID, .dlc = 8 };
    memcpy(f.data, d, 8);
    (void)uds_server_on_frame(&srv, &f, now_ns);
    (void)uds_server_poll(&srv, now_ns);
}

/* S3 stands still while a multi-frame request is arriving: a WriteDataByIdentifier of 20
 * bytes that begins 4.6 s after the last request and ends 5.6 s after it is answered in
 * the extended session (0x13, the length the application refuses), not refused as
 * outside it (0x7F) because the session ran out halfway. */
static void test_s3_waits_for_a_request_being_received(void)
{
    setup();
    POS(0x10, 0x03);
    now_ns += 4600 * MS;
    (void)uds_server_poll(&srv, now_ns);
    const uint8_t ff[8] = { 0x10, 20, 0x2E, 0x12, 0x34, 1, 2, 3 };
    const uint8_t cf1[8] = { 0x21, 4, 5, 6, 7, 8, 9, 10 };
    const uint8_t cf2[8] = { 0x22, 11, 12, 13, 14, 15, 16, 17 };
    to_server(ff);
    now_ns += 600 * MS;   /* 5.2 s: S3 would have run out here */
    to_server(cf1);
    now_ns += 400 * MS;
    to_server(cf2);
    uint8_t o[16];
    CHECK_EQ_INT(response(o), 3);
    CHECK_EQ_INT(o[0], 0x7F);
    CHECK_EQ_INT(o[1], 0x2E);
    CHECK_EQ_INT(o[2], 0x13);
    /* and it runs again from the answer: 5 s of silence still ends the session */
    now_ns += 5000 * MS;
    pump();
    NRC(0x7F, 0x2E, 0x12, 0x34, 0x00, 0x01);
}

static void test_security(void)
{
    setup();
    POS(0x10, 0x02);
    NRC(0x33, 0x31, 0x01, 0xFF, 0x00);      /* locked */
    NRC(0x33, 0x34, 0x00, 0x44, 0, 0, 0, 0, 0, 0, 0, 16);
    NRC(0x24, 0x27, 0x02, 1, 2, 3, 4, 5, 6, 7, 8);   /* key before seed */
    NRC(0x12, 0x27, 0x03);
    NRC(0x13, 0x27, 0x01, 0x00);
    POS(0x27, 0x01);
    NRC(0x13, 0x27, 0x02, 1, 2);
    POS(0x27, 0x01);
    NRC(0x35, 0x27, 0x02, 0, 0, 0, 0, 0, 0, 0, 0);   /* wrong key 1 */
    NRC(0x24, 0x27, 0x02, 0, 0, 0, 0, 0, 0, 0, 0);   /* one key per seed */
    POS(0x27, 0x01);
    NRC(0x35, 0x27, 0x02, 0, 0, 0, 0, 0, 0, 0, 0);   /* 2 */
    POS(0x27, 0x01);
    NRC(0x36, 0x27, 0x02, 0, 0, 0, 0, 0, 0, 0, 0);   /* 3: limit */
    CHECK_EQ_INT(stored_attempts, 3);
    NRC(0x37, 0x27, 0x01);                           /* delay running */
    /* a reset does not clear it: the attempts were persisted, the delay restarts */
    now_ns += 9000 * MS;
    server_boot();
    POS(0x10, 0x02);
    now_ns += 9000 * MS;
    POS(0x3E, 0x00);
    NRC(0x37, 0x27, 0x01);
    now_ns += 1001 * MS;
    POS(0x3E, 0x00);
    unlock();
    CHECK_EQ_INT(stored_attempts, 0);
    uint8_t o[64];
    const uint8_t s[] = { 0x27, 0x01 };
    CHECK_EQ_INT(req(s, sizeof s, o), 2 + UDS_SEED_LEN);   /* unlocked: zero seed */
    CHECK_EQ_INT(o[2] | o[3] | o[9], 0);
    /* a session change relocks */
    POS(0x10, 0x03);
    POS(0x10, 0x02);
    NRC(0x33, 0x31, 0x01, 0xFF, 0x00);
}

static void test_download(void)
{
    setup();
    POS(0x10, 0x02);
    unlock();
    NRC(0x24, 0x36, 0x01, 0xAA);            /* TransferData without RequestDownload */
    NRC(0x24, 0x37);                        /* exit without download */
    NRC(0x13, 0x34, 0x00, 0x44, 0, 0, 0);   /* ALFID says 8 bytes, 3 given */
    NRC(0x31, 0x34, 0x11, 0x44, 0, 0, 0, 0, 0, 0, 0, 16);   /* compressed */
    NRC(0x31, 0x34, 0x00, 0x44, 0, 0, 0, 0, 0x00, 0x10, 0x00, 0x00);   /* too large */
    NRC(0x31, 0x34, 0x00, 0x44, 0, 0, 0, 4, 0, 0, 0, 16);   /* address */
    uint8_t o[64];
    /* 300 one-byte blocks + 1: the counter wraps 0xFF -> 0x00 */
    const uint8_t rd[] = { 0x34, 0x00, 0x44, 0, 0, 0, 0, 0, 0, 0x01, 0x2D };   /* 301 bytes */
    CHECK_EQ_INT(req(rd, sizeof rd, o), 4);
    CHECK_EQ_INT(o[1], 0x20);
    CHECK_EQ_INT((o[2] << 8) | o[3], FH_UDS_BLOCK_LEN);
    NRC(0x22, 0x34, 0x00, 0x44, 0, 0, 0, 0, 0, 0, 0, 16);   /* already active */
    NRC(0x73, 0x36, 0x02, 0xAA);            /* first block must be 1 */
    NRC(0x13, 0x36);
    writes = 0;
    for (int i = 1; i <= 300; i++) {
        uint8_t t[3] = { 0x36, (uint8_t)i, (uint8_t)i };
        CHECK_EQ_INT(req(t, sizeof t, o), 2);
        CHECK_EQ_INT(o[0], 0x76);
        CHECK_EQ_INT(o[1], (uint8_t)i);
        if (i == 10) {
            CHECK_EQ_INT(req(t, sizeof t, o), 2);   /* repeated: accepted, not rewritten */
            CHECK_EQ_INT(o[0], 0x76);
        }
    }
    CHECK_EQ_INT(writes, 300);
    NRC(0x73, 0x36, 0x2E, 0xAA);            /* skips 0x2D */
    NRC(0x24, 0x37);                        /* exit with 1 byte missing */
    NRC(0x31, 0x36, 0x2D, 0xAA, 0xBB);      /* more than announced */
    POS(0x36, 0x2D, 0xAA);
    NRC(0x13, 0x37, 0x00);
    POS(0x37);
    NRC(0x24, 0x36, 0x2E, 0xAA);            /* download over */
    /* a block above maxNumberOfBlockLength */
    static uint8_t big[FH_UDS_BLOCK_LEN + 1];
    big[0] = 0x36;
    big[1] = 0x01;
    const uint8_t rd2[] = { 0x34, 0x00, 0x44, 0, 0, 0, 0, 0, 0, (uint8_t)(FH_UDS_BLOCK_LEN >> 8),
                            (uint8_t)FH_UDS_BLOCK_LEN };
    CHECK_EQ_INT(req(rd2, sizeof rd2, o), 4);
    /* one byte above: ISO-TP refuses it with a FC overflow, so UDS never sees it */
    CHECK_EQ_INT(req(big, sizeof big, o), 0);
    CHECK_EQ_INT(srv.link.counters.rx_aborted, 1);
    CHECK_EQ_INT(req(big, FH_UDS_BLOCK_LEN, o), 2);   /* a full block, multi-frame */
    CHECK_EQ_INT(o[0], 0x76);
}

static void test_pending_and_reset(void)
{
    setup();
    POS(0x10, 0x02);
    unlock();
    NRC(0x31, 0x31, 0x01, 0x12, 0x34);      /* unknown routine */
    NRC(0x12, 0x31, 0x02, 0xFF, 0x00);
    NRC(0x13, 0x31, 0x01, 0xFF);
    /* a long routine: 0x78 first, the result after the polls */
    const uint8_t rs[] = { 0x31, 0x01, 0xFF, 0x00 };
    CHECK_EQ_INT(isotp_send(&cli, rs, sizeof rs, now_ns), 0);
    struct fh_can_frame f;
    while (can_fake_take(&cli_fake, &f) == 0) {
        (void)uds_server_on_frame(&srv, &f, now_ns);
    }
    CHECK_EQ_INT(can_fake_take(&srv_fake, &f), 0);
    CHECK_EQ_INT(f.data[0], 3);
    CHECK_EQ_INT(f.data[1], 0x7F);
    CHECK_EQ_INT(f.data[3], 0x78);
    pump();
    uint16_t n = 0;
    const uint8_t *m = isotp_rx_message(&cli, &n);
    CHECK(m != NULL && n == 5 && m[0] == 0x71 && m[2] == 0xFF && m[4] == 0);
    isotp_rx_release(&cli);
    /* ECUReset: the positive response goes out, then the reset */
    resets = 0;
    uint8_t o[8];
    const uint8_t er[] = { 0x11, 0x01 };
    CHECK_EQ_INT(req(er, sizeof er, o), 2);
    CHECK_EQ_INT(o[0], 0x51);
    CHECK_EQ_INT(resets, 1);
    NRC(0x12, 0x11, 0x02);
}

/* Every service with a sub-function echoes it (bit 7 clear) and honours bit 7, the
 * suppressPosRspMsgIndicationBit (ISO 14229-1 8.2.2); negative responses still go out. */
static void test_subfunction_echo_and_suppress(void)
{
    setup();
    uint8_t o[64];
    /* a response with another second byte first: TesterPresent must not reuse it */
    const uint8_t rd[] = { 0x22, 0xF1, 0x86 };
    CHECK_EQ_INT(req(rd, sizeof rd, o), 4);
    const uint8_t tp[] = { 0x3E, 0x00 };
    CHECK_EQ_INT(req(tp, sizeof tp, o), 2);
    CHECK(o[0] == 0x7E && o[1] == 0x00);
    static const uint8_t sessions[] = { 0x01, 0x03, 0x02 };
    for (unsigned i = 0; i < sizeof sessions; i++) {
        const uint8_t r[] = { 0x10, sessions[i] };
        CHECK_EQ_INT(req(r, sizeof r, o), 6);
        CHECK(o[0] == 0x50 && o[1] == sessions[i]);
    }
    const uint8_t seed[] = { 0x27, 0x01 };
    CHECK_EQ_INT(req(seed, sizeof seed, o), 2 + UDS_SEED_LEN);
    CHECK(o[0] == 0x67 && o[1] == 0x01);
    uint8_t key[2 + UDS_KEY_LEN] = { 0x27, 0x82 };   /* sendKey, suppressed */
    m_key(NULL, &o[2], &key[2]);
    CHECK_EQ_INT(req(key, sizeof key, o), 0);
    CHECK_EQ_INT(srv.unlocked, 1);                    /* done, only not answered */
    const uint8_t rr[] = { 0x31, 0x03, 0xFF, 0x00 };
    CHECK_EQ_INT(req(rr, sizeof rr, o), 5);
    CHECK(o[0] == 0x71 && o[1] == 0x03 && o[4] == 0x5A);
    const uint8_t rr_quiet[] = { 0x31, 0x83, 0xFF, 0x00 };
    CHECK_EQ_INT(req(rr_quiet, sizeof rr_quiet, o), 0);
    NRC(0x31, 0x31, 0x83, 0x12, 0x34);               /* an NRC is never suppressed */
    const uint8_t tp_quiet[] = { 0x3E, 0x80 };
    CHECK_EQ_INT(req(tp_quiet, sizeof tp_quiet, o), 0);
    const uint8_t dsc_quiet[] = { 0x10, 0x83 };
    CHECK_EQ_INT(req(dsc_quiet, sizeof dsc_quiet, o), 0);
    CHECK_EQ_INT(srv.session, UDS_SESSION_EXTENDED);
    resets = 0;
    const uint8_t er_quiet[] = { 0x11, 0x81 };
    CHECK_EQ_INT(req(er_quiet, sizeof er_quiet, o), 0);
    CHECK_EQ_INT(resets, 1);
    const uint8_t er[] = { 0x11, 0x03 };
    CHECK_EQ_INT(req(er, sizeof er, o), 2);
    CHECK(o[0] == 0x51 && o[1] == 0x03);
}

/* A single frame on the functional id; returns the response length (0: none). */
static uint16_t functional(const uint8_t *r, uint8_t n, uint8_t pci, uint8_t *resp)
{
    struct fh_can_frame f = { .id = UDS_FUNCTIONAL_REQUEST, .dlc = 8 };
    memset(f.data, 0xCC, sizeof f.data);
    f.data[0] = pci;
    memcpy(&f.data[1], r, n);
    CHECK_EQ_INT(uds_server_on_functional(&srv, &f, now_ns), 0);
    return response(resp);
}

static void test_functional_addressing(void)
{
    setup();
    uint8_t o[64];
    const uint8_t tp[] = { 0x3E, 0x00 };
    CHECK_EQ_INT(functional(tp, 2, 2, o), 2);
    CHECK(o[0] == 0x7E && o[1] == 0x00);
    const uint8_t tp_quiet[] = { 0x3E, 0x80 };
    CHECK_EQ_INT(functional(tp_quiet, 2, 2, o), 0);
    const uint8_t dsc[] = { 0x10, 0x03 };
    CHECK_EQ_INT(functional(dsc, 2, 2, o), 6);
    CHECK(o[0] == 0x50 && o[1] == 0x03 && srv.session == UDS_SESSION_EXTENDED);
    const uint8_t rd[] = { 0x22, 0x12, 0x34 };
    CHECK_EQ_INT(functional(rd, 3, 3, o), 5);
    CHECK(o[0] == 0x62 && o[3] == 0xAB);
    /* silent where ISO 14229-1 7.5 keeps NRCs 0x11, 0x12, 0x31, 0x7E, 0x7F silent */
    const uint8_t rd_unknown[] = { 0x22, 0x99, 0x99 };
    CHECK_EQ_INT(functional(rd_unknown, 3, 3, o), 0);
    const uint8_t tp_bad_sub[] = { 0x3E, 0x05 };
    CHECK_EQ_INT(functional(tp_bad_sub, 2, 2, o), 0);
    /* other NRCs are sent */
    const uint8_t tp_long[] = { 0x3E, 0x00, 0x00 };
    CHECK_EQ_INT(functional(tp_long, 3, 3, o), 3);
    CHECK(o[0] == 0x7F && o[1] == 0x3E && o[2] == 0x13);
    /* services not offered functionally, a first frame, a bad length: no answer */
    const uint8_t wdbi[] = { 0x2E, 0x12, 0x34, 0x00, 0x01 };
    CHECK_EQ_INT(functional(wdbi, 5, 5, o), 0);
    const uint8_t unknown[] = { 0x85, 0x01 };
    CHECK_EQ_INT(functional(unknown, 2, 2, o), 0);
    CHECK_EQ_INT(functional(tp, 2, 0x10, o), 0);
    CHECK_EQ_INT(functional(tp, 2, 0x08, o), 0);
    CHECK_EQ_INT(functional(tp, 2, 0x00, o), 0);
    /* physical requests are unaffected afterwards: NRCs answered again */
    NRC(0x11, 0x85, 0x01);
}


/* Attack table, SecurityAccess brute force: an attacker who sends a wrong key whenever the
 * drive hands out a seed, for an hour of simulated time, keeping the session open, once
 * going straight on and once power-cycling the drive after every wrong key. Returns the
 * keys the drive checked per second. */
static double brute_force_keys_per_s(bool power_cycle)
{
    setup();
    POS(0x10, 0x02);
    const uint64_t span_ns = 3600ull * 1000u * MS, t0 = now_ns;
    unsigned tried = 0;
    while (now_ns - t0 < span_ns) {
        uint8_t o[64];
        const uint8_t s[] = { 0x27, 0x01 };
        uint16_t n = req(s, sizeof s, o);
        if (n == 2u + UDS_SEED_LEN && o[0] == 0x67) {
            uint8_t k[2 + UDS_KEY_LEN] = { 0x27, 0x02 };
            m_key(NULL, &o[2], &k[2]);
            k[2] ^= 1u;                                  /* any key but the right one */
            n = req(k, sizeof k, o);
            CHECK(n == 3u && o[0] == 0x7F && (o[2] == 0x35 || o[2] == 0x36));
            tried++;
            if (power_cycle) {
                server_boot();
                POS(0x10, 0x02);
            }
        } else {
            CHECK(n == 3u && o[0] == 0x7F && o[2] == 0x37);   /* the delay runs */
        }
        now_ns += 100u * MS;
    }
    /* at most the attempts before the limit, then one per delay */
    CHECK(tried <= UDS_MAX_ATTEMPTS + 3600u * 1000u / UDS_DELAY_MS + 1u);
    return tried / 3600.0;
}

static void test_brute_force(void)
{
    const double straight = brute_force_keys_per_s(false);
    const double cycled = brute_force_keys_per_s(true);
    const double rate = straight > cycled ? straight : cycled;
    /* the attacker's expected time is half of this: the key space over the best rate */
    const double space = ldexp(1.0, 8 * (int)UDS_KEY_LEN);
    const double years = space / rate / (365.25 * 86400.0);
    printf("  brute force: %.4f keys/s going on, %.4f keys/s power-cycling; 2^%u keys "
           "exhausted in %.3g years\n", straight, cycled, 8u * UDS_KEY_LEN, years);
    CHECK(rate > 0.0);
    CHECK(years > 1e9);
}

int main(void)
{
    test_sessions_and_lengths();
    test_s3_waits_for_a_request_being_received();
    test_security();
    test_brute_force();
    test_download();
    test_pending_and_reset();
    test_subfunction_echo_and_suppress();
    test_functional_addressing();
    return fh_test_done("test_uds_server");
}
