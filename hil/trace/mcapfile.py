"""Record-level reading of an MCAP file that tolerates a file cut short.

mcap's own readers stop at the first incomplete record (StreamReader) or need the
summary at the end of the file (SeekingReader), and neither checks attachment CRCs.
After a kill -9 there is no summary, and the interesting data is everything before
the cut, so this reads the file record by record and says what it found: every
complete record, the problems (bad CRCs, a cut), and where the good data ends. The
record bodies are parsed with mcap's own record classes, except messages, which are
unpacked directly (there are hundreds of thousands of them).
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    Schema,
    Statistics,
)

from hil.trace.errors import TraceUnreadableError

MAGIC = b"\x89MCAP0\r\n"
_REC = struct.Struct("<BQ")  # opcode, body length
_MSG = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_FOOTER_BODY = 8 + 8 + 4


@dataclass
class Msg:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class ChunkInfo:
    offset: int
    n_messages: int
    salvaged: bool = False  # decompressed from a chunk cut short: no CRC to check


@dataclass
class McapScan:
    """Everything found in one MCAP file, in file order."""

    path: Path
    size: int
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Msg] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    chunks: list[ChunkInfo] = field(default_factory=list)
    data_end: DataEnd | None = None
    statistics: Statistics | None = None
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    footer: Footer | None = None
    problems: list[str] = field(default_factory=list)
    good_until: int = 0  # byte offset just after the last complete, undamaged record
    cut: bool = False  # the file ends inside a record or before its footer

    @property
    def finished(self) -> bool:
        return self.footer is not None and not self.cut

    def channel_by_topic(self) -> dict[str, Channel]:
        return {c.topic: c for c in self.channels.values()}


def _body_stream(body: bytes) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(body))


def _parse_inner(buf: bytes, scan: McapScan, *, partial: bool) -> int:
    """Records inside a chunk's decompressed data; returns the number of messages.

    With ``partial`` the data may end inside a record, which is then dropped.
    """
    n = 0
    pos, end = 0, len(buf)
    msgs = scan.messages
    while pos + 9 <= end:
        op, length = _REC.unpack_from(buf, pos)
        start = pos + 9
        stop = start + length
        if stop > end:
            if not partial:
                raise ValueError(f"record (opcode 0x{op:02x}) overruns its chunk")
            break
        if op == Opcode.MESSAGE:
            cid, seq, lt, pt = _MSG.unpack_from(buf, start)
            msgs.append(Msg(cid, seq, lt, pt, buf[start + 22:stop]))
            n += 1
        elif op == Opcode.SCHEMA:
            s = Schema.read(_body_stream(buf[start:stop]))
            scan.schemas.setdefault(s.id, s)
        elif op == Opcode.CHANNEL:
            c = Channel.read(_body_stream(buf[start:stop]))
            scan.channels.setdefault(c.id, c)
        pos = stop
    return n


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(chunk.data,
                                                       max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame  # type: ignore[import-not-found]
        return bytes(lz4.frame.decompress(chunk.data))
    if chunk.compression == "":
        return chunk.data
    raise ValueError(f"unsupported chunk compression {chunk.compression!r}")


def _salvage_chunk(body: bytes, scan: McapScan, offset: int) -> None:
    """The complete records at the start of a chunk that the file cuts short."""
    try:
        st = _body_stream(body)
        st.read8(), st.read8(), st.read8(), st.read4()  # times, uncompressed size, crc
        compression = st.read_prefixed_string()
        st.read8()  # compressed size (its data is not all there)
        data = body[st.count:]
    except (struct.error, EOFError, EndOfFile, ValueError, UnicodeDecodeError):
        return  # cut inside the chunk's own header (mcap's EndOfFile is no EOFError)
    if compression == "zstd":
        import zstandard
        try:
            raw = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        except zstandard.ZstdError:
            return
    elif compression == "":
        raw = data
    else:
        return  # lz4 frames cannot be read partially here
    n = _parse_inner(raw, scan, partial=True)
    if n:
        scan.chunks.append(ChunkInfo(offset, n, salvaged=True))


def scan_mcap(path: Path, *, salvage: bool = False) -> McapScan:
    """Read ``path`` record by record; raises TraceUnreadableError if it is not an MCAP file.

    Damage and a missing end are reported in ``problems``; reading stops at the first
    record that is cut short or whose CRC is wrong. With ``salvage``, the complete
    messages at the start of a chunk that is cut short are kept too.
    """
    try:
        buf = path.read_bytes()
    except OSError as e:
        raise TraceUnreadableError(path, f"cannot read: {e.strerror}") from e
    return scan_bytes(buf, path, salvage=salvage)


def scan_bytes(buf: bytes, path: Path, *, salvage: bool = False) -> McapScan:
    """scan_mcap of bytes already read; ``path`` names them in messages."""
    scan = McapScan(path, len(buf))
    if not buf.startswith(MAGIC):
        what = "is empty" if not buf else "does not start with the MCAP magic"
        raise TraceUnreadableError(path, f"not an MCAP file: it {what}")
    pos = len(MAGIC)
    scan.good_until = pos
    in_summary = False
    summary_start = 0
    while True:
        if pos == len(buf):
            scan.cut = True
            scan.problems.append(f"the file ends at byte {pos} without a footer "
                                 "(the writer did not finish: killed?)")
            break
        if pos + 9 > len(buf):
            scan.cut = True
            scan.problems.append(f"cut short at byte {len(buf)}: incomplete record header "
                                 f"at byte {pos}")
            break
        op, length = _REC.unpack_from(buf, pos)
        start, stop = pos + 9, pos + 9 + length
        if stop > len(buf):
            scan.cut = True
            name = Opcode(op).name if op in Opcode._value2member_map_ else f"0x{op:02x}"
            scan.problems.append(f"cut short at byte {len(buf)}: the {name} record at byte "
                                 f"{pos} needs {length} bytes, {len(buf) - start} are there")
            if salvage and op == Opcode.CHUNK:
                _salvage_chunk(buf[start:], scan, pos)
            break
        body = buf[start:stop]
        try:
            done = _record(op, body, pos, buf, scan, in_summary, summary_start)
        except (struct.error, EOFError, ValueError, UnicodeDecodeError) as e:
            scan.problems.append(f"damaged record (opcode 0x{op:02x}) at byte {pos}: {e}")
            break
        if op == Opcode.DATA_END:
            in_summary = True
            summary_start = stop
        pos = stop
        if not in_summary:
            scan.good_until = pos
        if done:
            if buf[pos:] != MAGIC:
                scan.problems.append(f"no MCAP magic after the footer at byte {pos}")
            break
    return scan


def _record(op: int, body: bytes, pos: int, buf: bytes, scan: McapScan,
            in_summary: bool, summary_start: int) -> bool:
    """Handle one complete record; returns True at the footer. Raises on damage."""
    if op == Opcode.HEADER:
        scan.header = Header.read(_body_stream(body))
    elif op == Opcode.CHUNK:
        chunk = Chunk.read(_body_stream(body))
        raw = _decompress(chunk)
        if chunk.uncompressed_crc and zlib.crc32(raw) != chunk.uncompressed_crc:
            raise ValueError(f"chunk CRC mismatch (stored 0x{chunk.uncompressed_crc:08x}, "
                             f"computed 0x{zlib.crc32(raw):08x})")
        if len(raw) != chunk.uncompressed_size:
            raise ValueError(f"chunk holds {len(raw)} bytes, its header says "
                             f"{chunk.uncompressed_size}")
        scan.chunks.append(ChunkInfo(pos, _parse_inner(raw, scan, partial=False)))
    elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
        if op == Opcode.SCHEMA:
            s = Schema.read(_body_stream(body))
            if in_summary and s.id in scan.schemas and scan.schemas[s.id] != s:
                scan.problems.append(f"schema {s.id} in the summary differs from the data's")
            scan.schemas.setdefault(s.id, s)
        else:
            c = Channel.read(_body_stream(body))
            if in_summary and c.id in scan.channels and scan.channels[c.id] != c:
                scan.problems.append(f"channel {c.id} in the summary differs from the data's")
            scan.channels.setdefault(c.id, c)
    elif op == Opcode.MESSAGE:
        cid, seq, lt, pt = _MSG.unpack_from(body, 0)
        scan.messages.append(Msg(cid, seq, lt, pt, body[22:]))
    elif op == Opcode.ATTACHMENT:
        (stored,) = struct.unpack_from("<I", body, len(body) - 4)
        if stored and zlib.crc32(body[:-4]) != stored:  # a stored 0 means "no CRC"
            raise ValueError("attachment CRC mismatch")
        scan.attachments.append(Attachment.read(_body_stream(body)))
    elif op == Opcode.METADATA:
        scan.metadata.append(Metadata.read(_body_stream(body)))
    elif op == Opcode.DATA_END:
        scan.data_end = DataEnd.read(_body_stream(body))
        crc = scan.data_end.data_section_crc
        if crc and zlib.crc32(buf[:pos]) != crc:
            raise ValueError("data section CRC mismatch")
    elif op == Opcode.STATISTICS:
        scan.statistics = Statistics.read(_body_stream(body))
    elif op == Opcode.CHUNK_INDEX:
        scan.chunk_indexes.append(ChunkIndex.read(_body_stream(body)))
    elif op == Opcode.FOOTER:
        scan.footer = Footer.read(_body_stream(body))
        f = scan.footer
        if f.summary_crc:
            first = f.summary_start if f.summary_start else pos
            got = zlib.crc32(buf[first:pos + 9 + 8 + 8])
            if got != f.summary_crc:
                raise ValueError(f"summary CRC mismatch (stored 0x{f.summary_crc:08x}, "
                                 f"computed 0x{got:08x})")
        if f.summary_start and f.summary_start != summary_start:
            scan.problems.append(f"footer says the summary starts at byte {f.summary_start}, "
                                 f"it starts at {summary_start}")
        return True
    # message indexes, attachment/metadata indexes, summary offsets: nothing to keep
    return False
