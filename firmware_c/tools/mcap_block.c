/*
 * mcap_block: the trace writer's per-message work in C, for hil/trace/mcapwrite.py
 * (ctypes, libforcehil_mcapblock.so). A host tool, not firmware.
 *
 * A block of a run's messages comes as parts, each sorted by its place in the block: a
 * part of one fixed layout is a template record (MCAP message header and ROS 1 payload
 * with the constant fields) and a column per varying field; a part of records already
 * serialized (the rare JSON messages) is those records back to back. mb_fill merges the
 * parts by place (a tie goes to the lower part, then to the earlier message: numpy's
 * stable argsort of the places concatenated), writes each record once, straight into the
 * chunk being filled, and notes its message index entry. Python does the rest: cutting,
 * compressing and writing chunks, the indexes and the summary.
 */
#include "mcap_block.h"

#include <string.h>

#define MSG_LEN_AT 1       /* uint64 record length (after opcode and this field) */
#define MSG_CHANNEL_AT 9   /* uint16 channel id */
#define MSG_SEQUENCE_AT 11 /* uint32 sequence */
#define MSG_LOG_TIME_AT 15 /* uint64 log time */
#define MSG_HEADER_SIZE 31

int32_t mb_abi_version(void) { return MB_ABI_VERSION; }

int32_t mb_sizes(int32_t which)
{
    switch (which) {
    case 0: return (int32_t)sizeof(struct mb_field);
    case 1: return (int32_t)sizeof(struct mb_part);
    case 2: return (int32_t)sizeof(struct mb_chunk);
    default: return -1;
    }
}

static uint64_t load_u64(const uint8_t *p)
{
    uint64_t v;
    memcpy(&v, p, sizeof v); /* the host is little-endian, as MCAP (checked by the caller) */
    return v;
}

static uint16_t load_u16(const uint8_t *p)
{
    uint16_t v;
    memcpy(&v, p, sizeof v);
    return v;
}

/* bytes of the next record of part p; 0 for a serialized one that is cut or too short */
static uint64_t next_size(const struct mb_part *p)
{
    if (p->records == NULL)
        return p->size;
    if (p->nbytes - p->at < MSG_HEADER_SIZE)
        return 0;
    uint64_t len = load_u64(p->records + p->at + MSG_LEN_AT);
    if (len < MSG_HEADER_SIZE - 9 || len > p->nbytes - p->at - 9)
        return 0;
    return 9 + len;
}

/* the record of part p's next message at dst (room checked by the caller) */
static void put_record(struct mb_part *p, uint8_t *dst, uint64_t size)
{
    uint64_t i = p->next;
    if (p->records != NULL) {
        memcpy(dst, p->records + p->at, size);
        p->at += size;
    } else {
        uint32_t seq = p->seq0 + (uint32_t)i;
        memcpy(dst, p->tmpl, size);
        memcpy(dst + MSG_SEQUENCE_AT, &seq, sizeof seq);
        for (uint32_t f = 0; f < p->n_fields; f++) {
            const struct mb_field *fl = &p->fields[f];
            uint8_t *to = dst + fl->offset;
            const uint8_t *from = fl->src + i * fl->width;
            switch (fl->width) { /* fixed sizes: a move each, not a call */
            case 1: *to = *from; break;
            case 2: memcpy(to, from, 2); break;
            case 4: memcpy(to, from, 4); break;
            case 8: memcpy(to, from, 8); break;
            default: memcpy(to, from, fl->width); break;
            }
        }
    }
    p->next = i + 1;
}

int32_t mb_fill(struct mb_part *parts, uint32_t n_parts, struct mb_chunk *c)
{
    for (;;) {
        if (c->used >= c->target)
            return MB_FULL;
        struct mb_part *best = NULL;
        for (uint32_t k = 0; k < n_parts; k++) {
            struct mb_part *p = &parts[k];
            if (p->next < p->n && (best == NULL || p->pos[p->next] < best->pos[best->next]))
                best = p;
        }
        if (best == NULL)
            return MB_DONE;
        uint64_t size = next_size(best);
        if (size < MSG_HEADER_SIZE)
            return MB_BAD_RECORD;
        if (size > c->cap - c->used || c->n_entries == c->entries_cap)
            return MB_NO_ROOM;
        uint8_t *dst = c->buf + c->used;
        put_record(best, dst, size);
        uint64_t e = c->n_entries++;
        c->entry_channel[e] = load_u16(dst + MSG_CHANNEL_AT);
        c->entry_time[e] = load_u64(dst + MSG_LOG_TIME_AT);
        c->entry_offset[e] = c->used;
        c->used += size;
    }
}

static void store_u64(uint8_t *p, uint64_t v) { memcpy(p, &v, sizeof v); }

uint64_t mb_index(const struct mb_chunk *c, uint64_t *count, uint32_t n_count, uint8_t *out)
{
    uint64_t *cursor = count + n_count;
    memset(count, 0, 2 * (uint64_t)n_count * sizeof *count);
    for (uint64_t e = 0; e < c->n_entries; e++) {
        if (c->entry_channel[e] >= n_count)
            return UINT64_MAX;
        count[c->entry_channel[e]]++;
    }
    uint64_t at = 0;
    for (uint32_t ch = 0; ch < n_count; ch++) {
        if (count[ch] == 0)
            continue;
        uint64_t bytes = MB_INDEX_ENTRY_SIZE * count[ch];
        uint16_t id = (uint16_t)ch;
        uint32_t array_len = (uint32_t)bytes;
        out[at] = MB_OP_MESSAGE_INDEX;
        store_u64(out + at + 1, 2 + 4 + bytes);
        memcpy(out + at + 9, &id, sizeof id);
        memcpy(out + at + 11, &array_len, sizeof array_len);
        cursor[ch] = at + MB_INDEX_HEADER_SIZE;
        at += MB_INDEX_HEADER_SIZE + bytes;
    }
    for (uint64_t e = 0; e < c->n_entries; e++) { /* file order within a channel */
        uint64_t *cur = &cursor[c->entry_channel[e]];
        store_u64(out + *cur, c->entry_time[e]);
        store_u64(out + *cur + 8, c->entry_offset[e]);
        *cur += MB_INDEX_ENTRY_SIZE;
    }
    return at;
}
