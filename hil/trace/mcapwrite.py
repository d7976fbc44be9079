"""A chunked MCAP writer that takes whole blocks of messages as numpy arrays.

mcap's own Writer builds every message record in Python, which at a million messages a
run is most of a SIL run's wall time. Here a block comes as parts (``add_parts``): per
topic of a fixed layout a template record and the columns of the fields that vary, and the
rare messages serialized; the library (firmware_c/tools/mcap_block.c) merges them by their
places into the chunk being filled, each record built once where it goes, with its index
entry, and numpy does the same where it is not built (``merge_parts``, ``add_records``);
single messages (``add_message``) go into the same chunks. A chunk's checksum, compression
and writing go to a thread of the writer's own. The small records (header, schemas, channels,
metadata, attachments, summary) are mcap's own record classes. Schemas and channels are
written before the chunks that use them (and again in the summary), so a file cut short
keeps them, as `hil trace recover` needs.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import struct
import sys
import zlib
from collections import defaultdict, deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, ClassVar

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
from numpy.lib.stride_tricks import as_strided

MAGIC = b"\x89MCAP0\r\n"
MSG_HEADER = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
MSG_HEADER_SIZE = MSG_HEADER.size  # 31
MSG_LOG_TIME_AT, MSG_PUBLISH_TIME_AT = 15, 23  # offsets in the header
# the same header as a numpy record, to serialize a block of messages in one go
MSG_HEADER_DTYPE = np.dtype([("op", "u1"), ("len", "<u8"), ("channel_id", "<u2"),
                             ("sequence", "<u4"), ("log_time", "<u8"),
                             ("publish_time", "<u8")])
assert MSG_HEADER_DTYPE.itemsize == MSG_HEADER_SIZE
# chunks waiting for the writer's thread, at most (some 1 MiB each, held until written):
# more than a SIL block's 22 (64 Ki ticks), so that a block compresses beside the next
MAX_PENDING_CHUNKS = 32
CHUNK_SLACK = 64 * 1024  # room past chunk_size: the message that reaches it goes in whole
_INDEX_HEADER_SIZE = 15  # a message index record: opcode, length, channel, array length
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])


def record_dtype(payload: np.dtype) -> np.dtype:
    """A message record (header and a fixed-layout payload) as one packed numpy record."""
    return np.dtype({"names": ["h", "p"], "formats": [MSG_HEADER_DTYPE, payload],
                     "offsets": [0, MSG_HEADER_SIZE],
                     "itemsize": MSG_HEADER_SIZE + payload.itemsize})


@dataclass
class FixedPart:
    """Messages of one channel and one fixed layout, built as they are written: the
    template record (header and payload: the constant fields), and per message the fields
    that vary as ``fields`` (offset in the record, contiguous column of the field's
    type). Message i's sequence is ``seq0`` + i; ``pos``, its place, does not decrease."""

    template: bytes
    fields: list[tuple[int, np.ndarray]]
    pos: np.ndarray
    channel: int
    log_time: np.ndarray
    seq0: int

    def __len__(self) -> int:
        return len(self.pos)

    def records(self) -> np.ndarray:
        """The records as rows of bytes (the writer without its library builds them so)."""
        n, w = len(self.pos), len(self.template)
        rec = np.empty((n, w), np.uint8)
        rec[:] = np.frombuffer(self.template, np.uint8)
        rec[:, 11:15] = (self.seq0 + np.arange(n, dtype=np.uint32)).view(np.uint8).reshape(n, 4)
        for off, col in self.fields:
            b = col.view(np.uint8).reshape(n, -1)
            rec[:, off:off + b.shape[1]] = b
        return rec


@dataclass
class SerializedPart:
    """Message records already serialized (``records``, back to back), in place order."""

    records: bytes
    pos: np.ndarray
    channels: np.ndarray
    log_time: np.ndarray
    sizes: np.ndarray

    def __len__(self) -> int:
        return len(self.pos)


Part = FixedPart | SerializedPart


def merge_parts(parts: list[Part]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The parts' records merged by place (stable: a tie goes to the earlier part) into
    one buffer: (buffer, channel, log time and size per message), in numpy."""
    parts = [p for p in parts if len(p)]
    pos = np.concatenate([p.pos for p in parts])
    size = np.concatenate([np.full(len(p), len(p.template), np.int64)
                           if isinstance(p, FixedPart) else p.sizes for p in parts])
    chans = np.concatenate([np.full(len(p), p.channel, np.int64) if isinstance(p, FixedPart)
                            else p.channels for p in parts])
    times = np.concatenate([p.log_time for p in parts]).astype(np.int64)
    order = np.argsort(pos, kind="stable")
    size_s = size[order]
    ends = np.cumsum(size_s)
    dest = np.empty(len(order), np.int64)
    dest[order] = ends - size_s  # where each message goes
    out = np.empty(int(ends[-1]) if len(ends) else 0, np.uint8)
    base = 0
    for p in parts:
        n = len(p)
        if isinstance(p, FixedPart):
            _scatter(out, dest[base:base + n], p.records())
        else:  # the few serialized ones: grouped by size
            starts = np.cumsum(p.sizes) - p.sizes
            buf = np.frombuffer(p.records, np.uint8)
            for w in np.unique(p.sizes).tolist():
                ks = np.flatnonzero(p.sizes == w)
                rows = as_strided(buf, shape=(len(buf) - w + 1, w), strides=(1, 1))[starts[ks]]
                _scatter(out, dest[base + ks], rows)
        base += n
    return out, chans[order], times[order], size_s


def _scatter(out: np.ndarray, dest: np.ndarray, rec: np.ndarray) -> None:
    """Row i of ``rec`` (n, w) to out[dest[i]:dest[i] + w]: out seen as overlapping w-byte
    records, one at every byte, so a record lands at any offset by one fancy index per
    message (not one per byte)."""
    n, w = rec.shape
    if n == 0:
        return
    at = as_strided(out, shape=(len(out) - w + 1, w), strides=(1, 1),
                    writeable=True).view(f"V{w}")[:, 0]
    at[dest] = np.ascontiguousarray(rec).view(f"V{w}")[:, 0]


# -- the library (firmware_c/tools/mcap_block.c) ------------------------------------------
LIB_ENV = "FORCEHIL_MCAPBLOCK_LIB"
LIB_NAME = "libforcehil_mcapblock.so"
ABI_VERSION = 1
MB_DONE, MB_FULL, MB_NO_ROOM, MB_BAD_RECORD = range(4)
_u32, _u64, _vp = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_void_p


class _Field(ctypes.Structure):
    _fields_: ClassVar[list[tuple[str, Any]]] = [("src", _vp), ("width", _u32),
                                                 ("offset", _u32)]


class _Part(ctypes.Structure):
    _fields_: ClassVar[list[tuple[str, Any]]] = [
        ("records", _vp), ("tmpl", _vp), ("fields", ctypes.POINTER(_Field)), ("pos", _vp),
        ("n", _u64), ("next", _u64), ("at", _u64), ("nbytes", _u64), ("size", _u32),
        ("n_fields", _u32), ("seq0", _u32), ("pad_", _u32)]


class _Chunk(ctypes.Structure):
    _fields_: ClassVar[list[tuple[str, Any]]] = [
        ("buf", _vp), ("cap", _u64), ("used", _u64), ("target", _u64),
        ("entry_channel", _vp), ("entry_time", _vp), ("entry_offset", _vp),
        ("entries_cap", _u64), ("n_entries", _u64)]


_LIB: list[ctypes.CDLL | None] = []  # [] until looked for, then [the library or None]


def native_library() -> ctypes.CDLL | None:
    """The library, built with the firmware (and by a SIL run); None where it is not
    built and cannot be: the writer then builds the records with numpy."""
    if _LIB:
        return _LIB[0]
    lib = None
    env = os.environ.get(LIB_ENV)
    if sys.byteorder == "little":  # the library writes its fields as the host stores them
        from hil.errors import EnvironmentProblemError
        from hil.firmware import BUILD_DIR, TRACE_WRITER_TARGET, cmake_build

        path = Path(env) if env else BUILD_DIR / LIB_NAME
        if not env and not path.is_file() and os.environ.get("FORCEHIL_IN_VM") != "1":
            with contextlib.suppress(EnvironmentProblemError):
                cmake_build(BUILD_DIR, TRACE_WRITER_TARGET, what="trace writer library")
        if path.is_file():
            lib = ctypes.CDLL(str(path))
            sizes = [ctypes.sizeof(t) for t in (_Field, _Part, _Chunk)]
            if lib.mb_abi_version() != ABI_VERSION or [lib.mb_sizes(i)
                                                       for i in range(3)] != sizes:
                raise EnvironmentProblemError(f"{path}: ABI mismatch with "
                                              "hil/trace/mcapwrite.py (rebuild: `make firmware`)")
            lib.mb_fill.argtypes = [ctypes.POINTER(_Part), _u32, ctypes.POINTER(_Chunk)]
            lib.mb_fill.restype = ctypes.c_int32
            lib.mb_index.argtypes = [ctypes.POINTER(_Chunk), _vp, _u32, _vp]
            lib.mb_index.restype = _u64
    _LIB.append(lib)
    return lib


def _addr(a: np.ndarray | bytes) -> int:
    if isinstance(a, bytes):
        return ctypes.cast(ctypes.c_char_p(a), ctypes.c_void_p).value or 0
    assert a.flags.c_contiguous
    return int(a.__array_interface__["data"][0])  # cheaper than a.ctypes


class McapBlockWriter:
    """Writes one MCAP file; ``chunk_size`` bounds a chunk's uncompressed bytes (a chunk is
    cut after the message that reaches it). ``native`` False: without the C library."""

    def __init__(self, f: IO[bytes], *, library: str, chunk_size: int, zstd_level: int,
                 threaded: bool = True, native: bool = True) -> None:
        import zstandard

        self._f = f
        self.chunk_size = chunk_size
        self._compression = "zstd"
        self._compress = zstandard.ZstdCompressor(level=zstd_level).compress
        self._pool = ThreadPoolExecutor(1, "mcap-chunks") if threaded else None
        self._pending: deque[Future[None]] = deque()
        self._lib = native_library() if native else None
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._counts: dict[int, int] = defaultdict(int)
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._n_messages = 0
        self._t0: int | None = None
        self._t1 = 0
        # the chunk being filled: its bytes, and per message its index entry
        self._buf = np.empty(0, np.uint8)
        self._used = 0
        self._e_chan = np.empty(0, np.uint16)
        self._e_time = np.empty(0, np.uint64)
        self._e_off = np.empty(0, np.uint64)
        self._n_ent = 0
        self._c = _Chunk()  # the library's view of the chunk being filled
        self._free: list[np.ndarray] = []  # chunk buffers the writer's thread is done with
        self._new_chunk()
        f.write(MAGIC)
        self._write(Header(profile="", library=library))

    @property
    def native(self) -> bool:
        return self._lib is not None

    def _write(self, rec: object) -> int:
        self._drain()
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

    def _new_chunk(self) -> None:
        """An empty chunk buffer: the last one belongs to the writer's thread until written."""
        self._buf = self._free.pop() if self._free else np.empty(
            self.chunk_size + CHUNK_SLACK, np.uint8)
        self._entries_for(len(self._buf))
        self._point()

    def _point(self) -> None:
        """The library's view of the buffers, set when they change (a.ctypes costs)."""
        c = self._c
        c.buf, c.cap = _addr(self._buf), len(self._buf)
        c.entry_channel, c.entry_time = _addr(self._e_chan), _addr(self._e_time)
        c.entry_offset, c.entries_cap = _addr(self._e_off), len(self._e_off)

    def _entries_for(self, cap: int) -> None:
        n = cap // MSG_HEADER_SIZE + 1  # a record is at least a header
        if len(self._e_chan) < n:
            for name in ("_e_chan", "_e_time", "_e_off"):
                old = getattr(self, name)
                new = np.empty(n, old.dtype)
                new[:self._n_ent] = old[:self._n_ent]
                setattr(self, name, new)

    def _grow(self, size: int) -> None:
        """Room for ``size`` more bytes in the chunk being filled."""
        if self._used + size > len(self._buf):
            buf = np.empty(max(2 * len(self._buf), self._used + size), np.uint8)
            buf[:self._used] = self._buf[:self._used]
            self._buf = buf
            self._entries_for(len(buf))
            self._point()

    def _put(self, data: np.ndarray | bytes, chans: np.ndarray | int,
             times: np.ndarray | int, offs: np.ndarray | int) -> None:
        """Records (data) into the chunk; their channels, log times and offsets in data."""
        n = len(data)
        self._grow(n)
        self._buf[self._used:self._used + n] = np.frombuffer(data, np.uint8) \
            if isinstance(data, bytes) else data
        k = self._n_ent
        m = 1 if isinstance(offs, int) else len(offs)
        self._e_chan[k:k + m], self._e_time[k:k + m] = chans, times
        self._e_off[k:k + m] = np.asarray(offs) + self._used
        self._n_ent += m
        self._used += n

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int) -> None:
        rec = MSG_HEADER.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                              publish_time) + data
        self._put(rec, channel_id, log_time, 0)
        self._counts[channel_id] += 1
        self._n_messages += 1
        self._times(log_time, log_time)
        if self._used >= self.chunk_size:
            self._flush_chunk()

    def _account(self, channel_ids: np.ndarray, t0: int, t1: int) -> None:
        for c, k in enumerate(np.bincount(channel_ids).tolist()):
            if k:
                self._counts[c] += k
        self._n_messages += len(channel_ids)
        self._times(t0, t1)

    def add_records(self, buf: np.ndarray, channel_ids: np.ndarray, log_times: np.ndarray,
                    sizes: np.ndarray) -> None:
        """Message records serialized back to back in ``buf`` (uint8), in log-time order;
        per message its channel, log time and record size."""
        n = len(sizes)
        if n == 0:
            return
        ends = np.cumsum(sizes, dtype=np.int64)
        starts = ends - sizes
        self._account(channel_ids, int(log_times.min()), int(log_times.max()))
        i = 0
        while i < n:
            room = self.chunk_size - self._used
            # messages i..j-1 fill the chunk in progress (at least one message)
            j = int(np.searchsorted(ends, starts[i] + room, side="right"))
            j = max(j, i + 1)
            a, b = int(starts[i]), int(ends[j - 1])
            self._put(buf[a:b], channel_ids[i:j], log_times[i:j], starts[i:j] - a)
            i = j
            if self._used >= self.chunk_size:
                self._flush_chunk()

    def add_parts(self, parts: list[Part]) -> None:
        """The messages of ``parts`` merged by place (a tie goes to the earlier part), each
        record built once, in the chunk (by the library, or merge_parts and add_records)."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return
        for p in parts:
            if len(p) > 1 and not bool(np.all(p.pos[1:] >= p.pos[:-1])):
                raise ValueError("a part's places decrease")
        lib = self._lib
        if lib is None:
            self.add_records(*merge_parts(parts))
            return
        self._account(np.concatenate([np.full(len(p), p.channel) if isinstance(p, FixedPart)
                                      else p.channels for p in parts]),
                      min(int(p.log_time.min()) for p in parts),
                      max(int(p.log_time.max()) for p in parts))
        keep: list[object] = []  # what the structures point into, alive while they are used
        cparts = (_Part * len(parts))()
        for cp, p in zip(cparts, parts, strict=True):
            pos = np.ascontiguousarray(p.pos, np.float64)
            keep.append(pos)
            cp.pos, cp.n = _addr(pos), len(p)
            if isinstance(p, FixedPart):
                fields = (_Field * len(p.fields))()
                for cf, (off, col) in zip(fields, p.fields, strict=True):
                    col = np.ascontiguousarray(col)
                    keep.append(col)
                    cf.src, cf.width, cf.offset = _addr(col), col.nbytes // len(col), off
                keep += [fields, p.template]
                cp.tmpl, cp.size, cp.seq0 = _addr(p.template), len(p.template), p.seq0
                cp.fields, cp.n_fields = fields, len(p.fields)
            else:
                keep.append(p.records)
                cp.records, cp.nbytes = _addr(p.records), len(p.records)
        c = self._c
        c.target = self.chunk_size
        while True:
            c.used, c.n_entries = self._used, self._n_ent
            status = lib.mb_fill(cparts, len(parts), ctypes.byref(c))
            self._used, self._n_ent = int(c.used), int(c.n_entries)
            if status == MB_DONE:
                break
            if status == MB_FULL:
                self._flush_chunk()
            elif status == MB_NO_ROOM:
                self._grow(len(self._buf))
            else:
                raise ValueError(f"mb_fill: a serialized record is malformed ({status})")
        del keep

    def _flush_chunk(self) -> None:
        if not self._used:
            return
        n = self._n_ent
        times = self._e_time[:n]
        t0, t1 = int(times.min()), int(times.max())
        index, counts = self._message_indexes()
        buf, used = self._buf, self._used
        self._used = self._n_ent = 0
        self._new_chunk()
        self._submit(buf, used, t0, t1, index, counts)

    def _message_indexes(self) -> tuple[bytes | np.ndarray, list[tuple[int, int]]]:
        """The chunk's message index records (one per channel, in channel order) and the
        channels with their numbers of entries."""
        n, n_count = self._n_ent, len(self._channels) + 1
        if self._lib is not None:
            count = np.empty(2 * n_count, np.uint64)
            out = np.empty(n_count * _INDEX_HEADER_SIZE + n * _INDEX_ENTRY.itemsize, np.uint8)
            c = self._c
            c.n_entries = n
            size = self._lib.mb_index(ctypes.byref(c), _addr(count), n_count, _addr(out))
            if size > len(out):
                raise ValueError("a message of an unregistered channel")
            k = count[:n_count]
            return out[:size], [(u, int(k[u])) for u in np.flatnonzero(k).tolist()]
        cids = self._e_chan[:n]
        by_channel = np.argsort(cids, kind="stable")  # radix sort: uint16
        entries = np.empty(n, dtype=_INDEX_ENTRY)
        entries["log_time"], entries["offset"] = self._e_time[:n][by_channel], \
            self._e_off[:n][by_channel]
        counts = np.bincount(cids)
        parts: list[bytes] = []
        a = 0
        for u in np.flatnonzero(counts).tolist():
            b = a + int(counts[u])
            body = entries[a:b].tobytes()
            parts += [struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(body), u, len(body)),
                      body]
            a = b
        return b"".join(parts), [(u, int(counts[u])) for u in np.flatnonzero(counts).tolist()]

    def _submit(self, buf: np.ndarray, used: int, t0: int, t1: int,
                index: bytes | np.ndarray, counts: list[tuple[int, int]]) -> None:
        """The chunk's checksum, compression and writing go to the writer's thread (zstd
        and zlib release the GIL), so that they run beside the next block's records."""
        if self._pool is None:
            self._write_chunk(buf, used, t0, t1, index, counts)
            return
        while len(self._pending) >= MAX_PENDING_CHUNKS:  # bounds the memory held
            self._pending.popleft().result()
        self._pending.append(self._pool.submit(self._write_chunk, buf, used, t0, t1, index,
                                               counts))

    def _drain(self) -> None:
        """Every chunk submitted is in the file (before any other record is written)."""
        while self._pending:
            self._pending.popleft().result()

    def _write_chunk(self, buf: np.ndarray, used: int, t0: int, t1: int,
                     index: bytes | np.ndarray, counts: list[tuple[int, int]]) -> None:
        data = buf[:used]
        packed = self._compress(data)
        f = self._f
        start = f.tell()
        head = struct.pack("<QQQI", t0, t1, used, zlib.crc32(data)) + \
            struct.pack("<I", len(self._compression)) + self._compression.encode() + \
            struct.pack("<Q", len(packed))
        f.write(struct.pack("<BQ", Opcode.CHUNK, len(head) + len(packed)))
        f.write(head)
        f.write(packed)
        index_start = f.tell()
        f.write(index)
        offsets: dict[int, int] = {}
        at = index_start
        for u, k in counts:
            offsets[u] = at
            at += _INDEX_HEADER_SIZE + k * _INDEX_ENTRY.itemsize
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=t0, message_end_time=t1, chunk_start_offset=start,
            chunk_length=index_start - start, message_index_offsets=offsets,
            message_index_length=at - index_start, compression=self._compression,
            compressed_size=len(packed), uncompressed_size=used))
        self._free.append(buf)  # list.append is atomic: the main thread takes it back

    def flush(self) -> None:
        self._flush_chunk()
        self._drain()
        self._f.flush()

    def close(self) -> None:
        """The chunks submitted written, the writer's thread ended (finish() does it; call it
        when a run ends without finish)."""
        try:
            self._drain()
        finally:
            if self._pool is not None:
                self._pool.shutdown()
                self._pool = None

    # -- the rest ----------------------------------------------------------------------
    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._flush_chunk()
        b = RecordBuilder()
        Metadata(name=name, metadata=data).write(b)
        rec = b.end()
        self._drain()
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
        self._drain()
        self._attachment_indexes.append(AttachmentIndex(
            offset=self._f.tell(), length=len(rec), create_time=create_time,
            log_time=log_time, data_size=len(data), name=name, media_type=media_type))
        self._f.write(rec)

    def finish(self) -> None:
        self._flush_chunk()
        self.close()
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
