/* mcap_block: the merge order (ties too), fixed-layout and serialized records, resuming
 * after a full chunk, and the refusals (no room, a bad record). */
#include <stdint.h>
#include <string.h>

#include "fh_test.h"
#include "mcap_block.h"

#define FIXED_SIZE 35 /* a 31-byte message header and a 4-byte payload */

static uint8_t out[4096];
static uint16_t e_chan[64];
static uint64_t e_time[64], e_off[64];

static struct mb_chunk chunk(uint64_t cap, uint64_t target, uint64_t entries)
{
    struct mb_chunk c;
    memset(&c, 0, sizeof c);
    c.buf = out;
    c.cap = cap;
    c.target = target;
    c.entry_channel = e_chan;
    c.entry_time = e_time;
    c.entry_offset = e_off;
    c.entries_cap = entries;
    return c;
}

/* a serialized message record with a payload of n bytes of value v */
static size_t serialized(uint8_t *dst, uint16_t chan, uint32_t seq, uint64_t log, size_t n,
                         uint8_t v)
{
    uint64_t len = 22 + n;
    dst[0] = 0x05;
    memcpy(dst + 1, &len, 8);
    memcpy(dst + 9, &chan, 2);
    memcpy(dst + 11, &seq, 4);
    memcpy(dst + 15, &log, 8);
    memcpy(dst + 23, &log, 8);
    memset(dst + 31, v, n);
    return 31 + n;
}

static uint32_t u32_at(const uint8_t *p)
{
    uint32_t v;
    memcpy(&v, p, 4);
    return v;
}

static uint64_t u64_at(const uint8_t *p)
{
    uint64_t v;
    memcpy(&v, p, 8);
    return v;
}

int main(void)
{
    /* part 0: fixed layout, channel 1, log time and payload varying */
    uint8_t tmpl[FIXED_SIZE];
    serialized(tmpl, 1, 0, 0, 4, 0xAA);
    uint64_t logs[3] = {100, 200, 300};
    uint32_t vals[3] = {7, 8, 9};
    struct mb_field fields[2] = {{(const uint8_t *)logs, 8, 15}, {(const uint8_t *)vals, 4, 31}};
    double pos0[3] = {0.0, 1.0, 2.0};
    /* part 1: serialized, channel 2, payloads of 2 and 5 bytes, at 1.0 (a tie) and 1.5 */
    uint8_t recs[128];
    size_t n1 = serialized(recs, 2, 0, 150, 2, 0x11);
    n1 += serialized(recs + n1, 2, 1, 250, 5, 0x22);
    double pos1[2] = {1.0, 1.5};
    struct mb_part parts[2];
    memset(parts, 0, sizeof parts);
    parts[0].tmpl = tmpl;
    parts[0].fields = fields;
    parts[0].n_fields = 2;
    parts[0].pos = pos0;
    parts[0].n = 3;
    parts[0].size = FIXED_SIZE;
    parts[0].seq0 = 40;
    parts[1].records = recs;
    parts[1].nbytes = n1;
    parts[1].pos = pos1;
    parts[1].n = 2;

    struct mb_chunk c = chunk(sizeof out, 1000, 64);
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_DONE);
    CHECK_EQ_INT(c.n_entries, 5);
    /* order: part 0 at 0, part 0 at 1 (the tie goes to the lower part), part 1 at 1,
     * part 1 at 1.5, part 0 at 2 */
    uint16_t want_chan[5] = {1, 1, 2, 2, 1};
    uint64_t want_time[5] = {100, 200, 150, 250, 300};
    uint64_t want_off[5] = {0, 35, 70, 103, 139};
    for (int i = 0; i < 5; i++) {
        CHECK_EQ_INT(e_chan[i], want_chan[i]);
        CHECK_EQ_INT(e_time[i], want_time[i]);
        CHECK_EQ_INT(e_off[i], want_off[i]);
    }
    CHECK_EQ_INT(c.used, 139 + FIXED_SIZE);
    CHECK_EQ_INT(u32_at(out + 35 + 11), 41); /* the fixed part's sequence */
    CHECK_EQ_INT(u32_at(out + 35 + 31), 8);   /* its field */
    CHECK_EQ_INT(u64_at(out + 35 + 23), 0);   /* a template byte that stays */
    CHECK_EQ_INT(out[70 + 31], 0x11);
    CHECK_EQ_INT(out[103 + 35], 0x22);
    CHECK_EQ_INT(u32_at(out + 139 + 31), 9);

    /* its message indexes: channel 1 (three entries), then 2 (two), in file order */
    uint8_t idx[256];
    uint64_t count[6];
    CHECK_EQ_INT(mb_index(&c, count, 3, idx), 2 * 15 + 5 * 16);
    CHECK_EQ_INT(count[1], 3);
    CHECK_EQ_INT(count[2], 2);
    CHECK_EQ_INT(idx[0], 0x07);
    CHECK_EQ_INT(u64_at(idx + 1), 6 + 48);
    CHECK_EQ_INT(idx[9] | idx[10] << 8, 1);
    CHECK_EQ_INT(u32_at(idx + 11), 48);
    CHECK_EQ_INT(u64_at(idx + 15), 100);
    CHECK_EQ_INT(u64_at(idx + 23), 0);
    CHECK_EQ_INT(u64_at(idx + 15 + 32), 300);
    CHECK_EQ_INT(u64_at(idx + 15 + 40), 139);
    CHECK_EQ_INT(idx[63], 0x07);
    CHECK_EQ_INT(idx[63 + 9], 2);
    CHECK_EQ_INT(u64_at(idx + 63 + 15), 150);
    CHECK_EQ_INT(u64_at(idx + 63 + 31), 250);
    CHECK_EQ_INT(u64_at(idx + 63 + 39), 103);
    CHECK(mb_index(&c, count, 2, idx) == UINT64_MAX); /* channel 2 is not below 2 */

    /* a chunk of target 60: full after two records, and the rest follows on resuming */
    parts[0].next = parts[1].next = parts[1].at = 0;
    c = chunk(sizeof out, 60, 64);
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_FULL);
    CHECK_EQ_INT(c.n_entries, 2);
    c.used = c.n_entries = 0;
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_FULL);
    CHECK_EQ_INT(c.n_entries, 2);
    CHECK_EQ_INT(e_time[0], 150);
    c.used = c.n_entries = 0;
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_DONE);
    CHECK_EQ_INT(c.n_entries, 1);
    CHECK_EQ_INT(e_time[0], 300);

    /* no room: in the buffer, in the entries */
    parts[0].next = parts[1].next = parts[1].at = 0;
    c = chunk(40, 1000, 64);
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_NO_ROOM);
    CHECK_EQ_INT(c.n_entries, 1);
    c = chunk(sizeof out, 1000, 2);
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_NO_ROOM);
    CHECK_EQ_INT(c.n_entries, 2);

    /* a serialized record whose length runs past the part, or is too short */
    uint64_t bad = 1000;
    memcpy(recs + 1, &bad, 8);
    parts[1].next = parts[1].at = 0;
    parts[0].n = 0;
    c = chunk(sizeof out, 1000, 64);
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_BAD_RECORD);
    bad = 3;
    memcpy(recs + 1, &bad, 8);
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_BAD_RECORD);
    parts[1].nbytes = 20;
    CHECK_EQ_INT(mb_fill(parts, 2, &c), MB_BAD_RECORD);
    CHECK_EQ_INT(c.n_entries, 0);
    return fh_test_done("test_mcap_block");
}
