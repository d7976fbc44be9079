/* mcap_block: message records of a trace block merged into MCAP chunks (mcap_block.c). */
#ifndef MCAP_BLOCK_H
#define MCAP_BLOCK_H

#include <stdint.h>

#define MB_ABI_VERSION 1

/* Keep in step with hil/trace/mcapwrite.py (ctypes Structures). */
struct mb_field { /* message i's bytes of a field: src[i * width .. +width) */
    const uint8_t *src;
    uint32_t width;
    uint32_t offset; /* in the record */
};

struct mb_part {
    const uint8_t *records;         /* serialized records back to back, or NULL: */
    const uint8_t *tmpl;            /* a fixed layout: the template record, */
    const struct mb_field *fields;  /* and the fields that vary */
    const double *pos;              /* the messages' places, non-decreasing */
    uint64_t n;                     /* messages */
    uint64_t next;                  /* cursor: the next message */
    uint64_t at;                    /* its byte offset in records */
    uint64_t nbytes;                /* of records */
    uint32_t size;                  /* a fixed layout's record size */
    uint32_t n_fields;
    uint32_t seq0;                  /* a fixed layout: message i's sequence is seq0 + i */
    uint32_t pad_;
};

struct mb_chunk { /* the chunk being filled and its message index entries */
    uint8_t *buf;
    uint64_t cap, used, target; /* bytes: room, used, a chunk's size */
    uint16_t *entry_channel;
    uint64_t *entry_time, *entry_offset;
    uint64_t entries_cap, n_entries;
};

enum mb_status {
    MB_DONE = 0,      /* every message of the parts is in */
    MB_FULL = 1,      /* used >= target: write the chunk, go on with an empty one */
    MB_NO_ROOM = 2,   /* the next record does not fit buf or the entries: grow them */
    MB_BAD_RECORD = 3 /* a serialized record shorter than a message header */
};

int32_t mb_abi_version(void);
int32_t mb_sizes(int32_t which); /* sizeof mb_field, mb_part, mb_chunk for 0, 1, 2 */
/* Moves messages of parts, in order of place, into c until it is full (MB_FULL), the
 * parts are done (MB_DONE) or the next one does not fit (MB_NO_ROOM); resumable. */
int32_t mb_fill(struct mb_part *parts, uint32_t n_parts, struct mb_chunk *c);

#define MB_OP_MESSAGE_INDEX 0x07
#define MB_INDEX_HEADER_SIZE 15 /* opcode, record length, channel id, array length */
#define MB_INDEX_ENTRY_SIZE 16  /* log time, offset in the chunk */
/* The message index records of chunk c into out (MB_INDEX_HEADER_SIZE per channel it has
 * and MB_INDEX_ENTRY_SIZE per message), one per channel in channel order, the entries in
 * file order; count (2 * n_count, scratch) ends with channel k's entries at k. Returns
 * the bytes written, UINT64_MAX for a channel id not below n_count. */
uint64_t mb_index(const struct mb_chunk *c, uint64_t *count, uint32_t n_count, uint8_t *out);

#endif
