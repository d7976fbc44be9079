/* ISO-TP on raw frames: segmentation both ways, block size and STmin, sequence numbers
 * wrapping, padding, timeouts, flow-control overflow and wait. Simulated time. */
#include <string.h>

#include "can_fake.h"
#include "fh_test.h"
#include "isotp.h"

#define MS 1000000ull

static struct can_fake fa, fb;
static struct hal_can ca, cb;
static struct isotp_link a, b;
static uint8_t arx[4095], atx[4095], brx[200], btx[4095];
static uint64_t now;

static void setup(uint8_t b_bs, uint8_t b_stmin)
{
    can_fake_init(&fa, &ca);
    can_fake_init(&fb, &cb);
    const struct isotp_config ac = { .rx_id = 0x781, .tx_id = 0x701, .padding = 0xCC };
    const struct isotp_config bc = { .rx_id = 0x701, .tx_id = 0x781, .padding = 0xAA,
                                     .block_size = b_bs, .st_min = b_stmin };
    CHECK_EQ_INT(isotp_init(&a, &ac, &ca, arx, sizeof arx, atx, sizeof atx), 0);
    CHECK_EQ_INT(isotp_init(&b, &bc, &cb, brx, sizeof brx, btx, sizeof btx), 0);
    now = 0;
}

/* One step: deliver what each side sent, then poll. Returns frames moved. */
static int step(void)
{
    struct fh_can_frame f;
    int n = 0;
    while (can_fake_take(&fa, &f) == 0) {
        CHECK_EQ_INT(f.dlc, 8);
        (void)isotp_on_frame(&b, &f, now);
        n++;
    }
    while (can_fake_take(&fb, &f) == 0) {
        CHECK_EQ_INT(f.dlc, 8);
        (void)isotp_on_frame(&a, &f, now);
        n++;
    }
    (void)isotp_poll(&a, now);
    (void)isotp_poll(&b, now);
    return n;
}

static void test_single_and_padding(void)
{
    setup(0, 0);
    const uint8_t m[] = { 0x22, 0xF1, 0x89 };
    CHECK_EQ_INT(isotp_send(&a, m, sizeof m, now), 0);
    struct fh_can_frame f;
    CHECK_EQ_INT(can_fake_take(&fa, &f), 0);
    CHECK_EQ_INT(f.id, 0x701);
    CHECK_EQ_INT(f.data[0], 0x03);
    CHECK_EQ_INT(f.data[4], 0xCC);
    CHECK_EQ_INT(f.data[7], 0xCC);
    (void)isotp_on_frame(&b, &f, now);
    uint16_t n = 0;
    const uint8_t *got = isotp_rx_message(&b, &n);
    CHECK(got != NULL && n == 3 && memcmp(got, m, 3) == 0);
    isotp_rx_release(&b);
    /* an unpadded peer (e.g. a kernel socket without padding) is accepted */
    const struct fh_can_frame sf = { .id = 0x701, .dlc = 3, .data = { 0x02, 0x3E, 0x00 } };
    (void)isotp_on_frame(&b, &sf, now);
    CHECK(isotp_rx_message(&b, &n) != NULL && n == 2);
    isotp_rx_release(&b);
    /* SF length 0, or longer than the frame: ignored */
    const struct fh_can_frame bad = { .id = 0x701, .dlc = 3, .data = { 0x05, 1, 2 } };
    (void)isotp_on_frame(&b, &bad, now);
    CHECK(isotp_rx_message(&b, &n) == NULL);
    /* other identifiers: ignored */
    const struct fh_can_frame other = { .id = 0x702, .dlc = 8, .data = { 0x01, 1 } };
    (void)isotp_on_frame(&b, &other, now);
    CHECK(isotp_rx_message(&b, &n) == NULL);
}

static void test_segmented_with_block_size_and_st_min(void)
{
    setup(4, 5);   /* b asks: 4 CFs per block, 5 ms apart */
    uint8_t m[150];
    for (unsigned i = 0; i < sizeof m; i++) {
        m[i] = (uint8_t)i;
    }
    CHECK_EQ_INT(isotp_send(&a, m, sizeof m, now), 0);
    int frames = 0;
    for (int t = 0; t < 400 && isotp_rx_message(&b, NULL) == NULL; t++) {
        frames += step();
        now += 1 * MS;
    }
    uint16_t n = 0;
    const uint8_t *got = isotp_rx_message(&b, &n);
    CHECK(got != NULL && n == sizeof m && memcmp(got, m, sizeof m) == 0);
    /* FF + 21 CF (SN wraps after 15) + 6 FC */
    CHECK_EQ_INT(frames, 1 + 21 + 6);
    CHECK(now >= 20 * 5 * MS / 2);   /* STmin was honoured */
    /* b -> a, a's FC says BS 0 STmin 0: all CFs in one poll */
    isotp_rx_release(&b);
    CHECK_EQ_INT(isotp_send(&b, m, sizeof m, now), 0);
    step();
    step();
    CHECK(isotp_rx_message(&a, &n) != NULL && n == sizeof m);
    CHECK(!isotp_tx_busy(&b));
}

static void test_errors(void)
{
    setup(0, 0);
    /* FF larger than b's buffer: FC overflow, and a's transfer is aborted */
    uint8_t m[300] = { 0 };
    CHECK_EQ_INT(isotp_send(&a, m, sizeof m, now), 0);
    step();
    step();
    CHECK(!isotp_tx_busy(&a));
    CHECK_EQ_INT(a.counters.tx_aborted, 1);
    /* wrong sequence number: reception aborted */
    const struct fh_can_frame ff = { .id = 0x701, .dlc = 8, .data = { 0x10, 20, 1, 2, 3, 4, 5, 6 } };
    const struct fh_can_frame cf2 = { .id = 0x701, .dlc = 8, .data = { 0x22, 1, 2, 3, 4, 5, 6, 7 } };
    (void)isotp_on_frame(&b, &ff, now);
    (void)isotp_on_frame(&b, &cf2, now);
    CHECK_EQ_INT(b.rx_state, ISOTP_RX_IDLE);
    CHECK_EQ_INT(b.counters.rx_aborted, 2);   /* the overflow above, and this one */
    /* FF that a SF could carry: ignored */
    const struct fh_can_frame ff7 = { .id = 0x701, .dlc = 8, .data = { 0x10, 7, 1, 2, 3, 4, 5, 6 } };
    (void)isotp_on_frame(&b, &ff7, now);
    CHECK_EQ_INT(b.rx_state, ISOTP_RX_IDLE);
    /* N_Cr: no CF within 1 s */
    (void)isotp_on_frame(&b, &ff, now);
    now += ISOTP_N_CR_NS;
    (void)isotp_poll(&b, now);
    CHECK_EQ_INT(b.rx_state, ISOTP_RX_IDLE);
    CHECK_EQ_INT(b.counters.rx_timeouts, 1);
    /* N_Bs: no FC within 1 s; FC WAIT renews it */
    while (can_fake_take(&fb, &(struct fh_can_frame){ 0 }) == 0) {
    }
    CHECK_EQ_INT(isotp_send(&a, m, 100, now), 0);
    const struct fh_can_frame wait = { .id = 0x781, .dlc = 3, .data = { 0x31, 0, 0 } };
    now += ISOTP_N_BS_NS - 1;
    (void)isotp_on_frame(&a, &wait, now);
    now += ISOTP_N_BS_NS - 1;
    (void)isotp_poll(&a, now);
    CHECK(isotp_tx_busy(&a));
    now += 2;
    (void)isotp_poll(&a, now);
    CHECK(!isotp_tx_busy(&a));
    CHECK_EQ_INT(a.counters.tx_timeouts, 1);
    CHECK_EQ_INT(isotp_send(&a, m, 4096, now), FH_ERR_RANGE);
    CHECK_EQ_INT(isotp_st_min_ns(0xF3), 300000);
    CHECK_EQ_INT(isotp_st_min_ns(0x80), 127 * MS);
}

/* Above 4095 bytes: the FF escape sequence (ISO 15765-2:2016), both ways, and its limits. */
static void test_escape_first_frame(void)
{
    static uint8_t big_rx[9000], big_tx[9000], m[8194];
    setup(8, 0);   /* BS 8: the fake controller's ring holds what one poll sends */
    const struct isotp_config ac = a.cfg, bc = b.cfg;
    CHECK_EQ_INT(isotp_init(&b, &bc, &cb, big_rx, sizeof big_rx, btx, sizeof btx), 0);
    CHECK_EQ_INT(isotp_init(&a, &ac, &ca, arx, sizeof arx, big_tx, sizeof big_tx), 0);
    for (unsigned i = 0; i < sizeof m; i++) {
        m[i] = (uint8_t)(i * 7u);
    }
    CHECK_EQ_INT(isotp_send(&a, m, sizeof m, now), 0);
    struct fh_can_frame f;
    CHECK_EQ_INT(can_fake_take(&fa, &f), 0);
    const uint8_t ff[8] = { 0x10, 0x00, 0x00, 0x00, 0x20, 0x02, m[0], m[1] };
    CHECK(memcmp(f.data, ff, sizeof ff) == 0);
    (void)isotp_on_frame(&b, &f, now);
    int frames = 1;
    for (int t = 0; t < 400 && isotp_rx_message(&b, NULL) == NULL; t++) {
        frames += step();
    }
    uint16_t n = 0;
    const uint8_t *got = isotp_rx_message(&b, &n);
    CHECK(got != NULL && n == sizeof m && memcmp(got, m, sizeof m) == 0);
    /* FF (2 data bytes) + 1171 CFs + an FC per 8 CFs */
    CHECK_EQ_INT(frames, 1 + 1171 + 147);
    isotp_rx_release(&b);
    /* 4095 bytes still go in a 12-bit FF */
    CHECK_EQ_INT(isotp_send(&a, m, 4095, now), 0);
    CHECK_EQ_INT(can_fake_take(&fa, &f), 0);
    CHECK(f.data[0] == 0x1F && f.data[1] == 0xFF && f.data[2] == m[0]);
    a.tx_state = ISOTP_TX_IDLE;
    /* an escape FF that a 12-bit FF could carry: ignored, no FC */
    while (can_fake_take(&fb, &f) == 0) {
    }
    const struct fh_can_frame esc_small = { .id = 0x701, .dlc = 8,
                                            .data = { 0x10, 0, 0, 0, 0x0F, 0xFF, 1, 2 } };
    (void)isotp_on_frame(&b, &esc_small, now);
    CHECK_EQ_INT(b.rx_state, ISOTP_RX_IDLE);
    CHECK(can_fake_take(&fb, &f) != 0);
    /* longer than the buffer (and than 16 bits): FC overflow */
    const struct fh_can_frame esc_huge = { .id = 0x701, .dlc = 8,
                                           .data = { 0x10, 0, 0, 0x01, 0x00, 0x00, 1, 2 } };
    (void)isotp_on_frame(&b, &esc_huge, now);
    CHECK_EQ_INT(b.rx_state, ISOTP_RX_IDLE);
    CHECK_EQ_INT(can_fake_take(&fb, &f), 0);
    CHECK_EQ_INT(f.data[0], 0x32);
}

int main(void)
{
    test_single_and_padding();
    test_segmented_with_block_size_and_st_min();
    test_errors();
    test_escape_first_frame();
    return fh_test_done("test_isotp");
}
