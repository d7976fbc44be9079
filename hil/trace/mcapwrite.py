"""A chunked MCAP writer that takes whole blocks of messages as numpy arrays.

mcap's own Writer builds every message record in Python, which at a million messages a
run is most of a SIL run's wall time. Here a block of fixed-layout records, already
serialized and merged in log-time order by the caller (``records``), is cut into chunks,
indexed and compressed without a Python step per message; single messages
(``add_message``) go into the same chunks. The small records (header, schemas, channels,
metadata, attachments, summary) are mcap's own record classes. Schemas and channels are
written before the chunks that use them (and again in the summary), so a file cut short
keeps them, as `hil trace recover` needs.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from typing import IO

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
MSG_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
MSG_HEADER_SIZE = MSG_HEADER.size  # 31
# the same header as a numpy record, to serialize a block of messages in one go
MSG_HEADER_DTYPE = np.dtype([("op", "u1"), ("len", "<u8"), ("channel_id", "<u2"),
                             ("sequence", "<u4"), ("log_time", "<u8"),
                             ("publish_time", "<u8")])
assert MSG_HEADER_DTYPE.itemsize == MSG_HEADER_SIZE
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])


def record_dtype(payload: np.dtype) -> np.dtype:
    """A message record (header and a fixed-layout payload) as one packed numpy record."""
    return np.dtype({"names": ["h", "p"], "formats": [MSG_HEADER_DTYPE, payload],
                     "offsets": [0, MSG_HEADER_SIZE],
                     "itemsize": MSG_HEADER_SIZE + payload.itemsize})


class McapBlockWriter:
    """Writes one MCAP file; ``chunk_size`` bounds a chunk's uncompressed bytes."""

    def __init__(self, f: IO[bytes], *, library: str, chunk_size: int, zstd_level: int) -> None:
        import zstandard

        self._f = f
        self.chunk_size = chunk_size
        self._zstd = zstandard.ZstdCompressor(level=zstd_level)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._counts: dict[int, int] = defaultdict(int)
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._n_messages = 0
        self._t0: int | None = None
        self._t1 = 0
        self._pieces: list[bytes | np.ndarray] = []
        self._size = 0
        self._idx_cid: list[np.ndarray] = []
        self._idx_time: list[np.ndarray] = []
        self._idx_off: list[np.ndarray] = []
        self._single: list[tuple[int, int, int]] = []  # channel, log time, offset
        f.write(MAGIC)
        self._write(Header(profile="", library=library))

    def _write(self, rec: object) -> int:
        b = RecordBuilder()
        rec.write(b)  # type: ignore[attr-defined]
        data = b.end()
        pos = self._f.tell()
        self._f.write(data)
        return pos

    # -- definitions -------------------------------------------------------------------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        self._schemas[sid] = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._flush_chunk()  # a chunk in progress may not use it yet: keep file order
        self._write(self._schemas[sid])
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        cid = len(self._channels) + 1
        self._channels[cid] = Channel(id=cid, topic=topic, message_encoding=message_encoding,
                                      schema_id=schema_id, metadata={})
        self._flush_chunk()
        self._write(self._channels[cid])
        return cid

    def schema_of(self, channel_id: int) -> Schema:
        return self._schemas[self._channels[channel_id].schema_id]

    def encoding_of(self, channel_id: int) -> str:
        return self._channels[channel_id].message_encoding

    # -- messages ----------------------------------------------------------------------
    def _times(self, t0: int, t1: int) -> None:
        self._t0 = t0 if self._t0 is None else min(self._t0, t0)
        self._t1 = max(self._t1, t1)

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int) -> None:
        rec = MSG_HEADER.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                              publish_time) + data
        self._single.append((channel_id, log_time, self._size))
        self._pieces.append(rec)
        self._size += len(rec)
        self._counts[channel_id] += 1
        self._n_messages += 1
        self._times(log_time, log_time)
        if self._size >= self.chunk_size:
            self._flush_chunk()

    def add_records(self, buf: np.ndarray, channel_ids: np.ndarray, log_times: np.ndarray,
                    sizes: np.ndarray) -> None:
        """Message records serialized back to back in ``buf`` (uint8), in log-time order;
        per message its channel, log time and record size."""
        n = len(sizes)
        if n == 0:
            return
        ends = np.cumsum(sizes, dtype=np.int64)
        starts = ends - sizes
        for c, k in enumerate(np.bincount(channel_ids).tolist()):
            if k:
                self._counts[c] += k
        self._n_messages += n
        self._times(int(log_times.min()), int(log_times.max()))
        i = 0
        while i < n:
            room = self.chunk_size - self._size
            # messages i..j-1 fill the chunk in progress (at least one message)
            j = int(np.searchsorted(ends, starts[i] + room, side="right"))
            j = max(j, i + 1)
            a, b = int(starts[i]), int(ends[j - 1])
            self._pieces.append(buf[a:b])
            self._idx_cid.append(channel_ids[i:j])
            self._idx_time.append(log_times[i:j])
            self._idx_off.append(starts[i:j] - a + self._size)
            self._size += b - a
            i = j
            if self._size >= self.chunk_size:
                self._flush_chunk()

    def _flush_chunk(self) -> None:
        if not self._pieces:
            return
        if self._single:
            s = np.array(self._single, dtype=np.int64).reshape(-1, 3)
            self._idx_cid.append(s[:, 0])
            self._idx_time.append(s[:, 1])
            self._idx_off.append(s[:, 2])
        cids = np.concatenate(self._idx_cid).astype(np.int64)
        times = np.concatenate(self._idx_time).astype(np.int64)
        offs = np.concatenate(self._idx_off).astype(np.int64)
        order = np.argsort(offs, kind="stable")  # file order (singles were appended last)
        cids, times, offs = cids[order], times[order], offs[order]
        p0 = self._pieces[0]
        # a chunk cut from one block is a slice of it: compress and check it in place
        data: bytes | memoryview = (memoryview(p0) if len(self._pieces) == 1
                                    and isinstance(p0, np.ndarray) else
                                    b"".join(p if isinstance(p, bytes) else p.tobytes()
                                             for p in self._pieces))
        packed = self._zstd.compress(data)
        t0, t1 = int(times.min()), int(times.max())
        start = self._f.tell()
        head = struct.pack("<QQQI", t0, t1, len(data), zlib.crc32(data)) + \
            struct.pack("<I", 4) + b"zstd" + struct.pack("<Q", len(packed))
        self._f.write(struct.pack("<BQ", Opcode.CHUNK, len(head) + len(packed)))
        self._f.write(head)
        self._f.write(packed)
        chunk_len = self._f.tell() - start
        index_start = self._f.tell()
        offsets: dict[int, int] = {}
        by_channel = np.argsort(cids, kind="stable")
        uniq, first = np.unique(cids[by_channel], return_index=True)
        bounds = [*first.tolist(), len(cids)]
        for u, a, b in zip(uniq.tolist(), bounds[:-1], bounds[1:], strict=True):
            sel = by_channel[a:b]
            entries = np.empty(len(sel), dtype=_INDEX_ENTRY)
            entries["log_time"], entries["offset"] = times[sel], offs[sel]
            body = entries.tobytes()
            offsets[u] = self._f.tell()
            self._f.write(struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(body), u,
                                      len(body)))
            self._f.write(body)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=start,
            chunk_length=chunk_len, message_index_offsets=offsets,
            message_index_length=self._f.tell() - index_start, compression="zstd",
            compressed_size=len(packed), uncompressed_size=len(data)))
        self._pieces, self._size, self._single = [], 0, []
        self._idx_cid, self._idx_time, self._idx_off = [], [], []

    def flush(self) -> None:
        self._flush_chunk()
        self._f.flush()

    # -- the rest ----------------------------------------------------------------------
    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._flush_chunk()
        b = RecordBuilder()
        Metadata(name=name, metadata=data).write(b)
        rec = b.end()
        self._metadata_indexes.append(MetadataIndex(offset=self._f.tell(), length=len(rec),
                                                    name=name))
        self._f.write(rec)

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str,
                       data: bytes) -> None:
        self._flush_chunk()
        b = RecordBuilder()
        Attachment(create_time=create_time, log_time=log_time, name=name,
                   media_type=media_type, data=data).write(b)
        rec = b.end()
        self._attachment_indexes.append(AttachmentIndex(
            offset=self._f.tell(), length=len(rec), create_time=create_time,
            log_time=log_time, data_size=len(data), name=name, media_type=media_type))
        self._f.write(rec)

    def finish(self) -> None:
        self._flush_chunk()
        self._write(DataEnd(data_section_crc=0))
        summary_start = self._f.tell()
        offsets: list[SummaryOffset] = []

        def group(op: Opcode, recs: list[object]) -> None:
            if not recs:
                return
            start = self._f.tell()
            for r in recs:
                self._write(r)
            offsets.append(SummaryOffset(group_opcode=op, group_start=start,
                                         group_length=self._f.tell() - start))

        group(Opcode.SCHEMA, list(self._schemas.values()))
        group(Opcode.CHANNEL, list(self._channels.values()))
        group(Opcode.STATISTICS, [Statistics(
            message_count=self._n_messages, schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._t0 or 0, message_end_time=self._t1,
            channel_message_counts=dict(self._counts))])
        group(Opcode.CHUNK_INDEX, list(self._chunk_indexes))
        group(Opcode.ATTACHMENT_INDEX, list(self._attachment_indexes))
        group(Opcode.METADATA_INDEX, list(self._metadata_indexes))
        offsets_start = self._f.tell()
        for o in offsets:
            self._write(o)
        self._write(Footer(summary_start=summary_start, summary_offset_start=offsets_start,
                           summary_crc=0))
        self._f.write(MAGIC)
        self._f.flush()
