"""`recover`: a finished MCAP from a trace whose writer was killed (no summary, no footer).

Every complete record before the cut is copied: schemas and channels (same ids and
order), metadata, attachments and messages (same times and sequence numbers). The
complete messages at the start of a chunk that the cut runs through are kept too; they
have no CRC to check (it covers the whole chunk), which the report says. A metadata
record `forcehil.recovery` says where the copy came from and what was lost.

When the run left its journal and the bus listener's spool beside the trace (hil/journal.py:
its recorder or the harness died before the trace was finished), the copy is written anew
from them instead, which loses nothing: every spooled frame and every truth row sent.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType, Writer

from hil.journal import journal_path, spool_path
from hil.trace.errors import TraceError
from hil.trace.format import CHUNK_SIZE, META_NAME, RECOVERY_META_NAME, TIME_ORIGIN_KEY
from hil.trace.mcapfile import McapScan, scan_mcap


@dataclass
class Recovery:
    source: Path
    out: Path
    messages: Counter[str] = field(default_factory=Counter)
    last_log_time_ns: dict[str, int] = field(default_factory=dict)
    salvaged_messages: int = 0
    problems: list[str] = field(default_factory=list)
    source_bytes: int = 0
    good_bytes: int = 0
    was_finished: bool = False
    rebuilt: bool = False  # written anew from the run's journal and spool
    origin_ns: int = 0  # log time of the run's virtual time 0 (0 in traces before it)

    @property
    def total(self) -> int:
        return sum(self.messages.values())


def default_out(path: Path) -> Path:
    return path.with_name(path.stem + ".recovered" + path.suffix)


def recover(path: Path, out: Path | None = None) -> Recovery:
    out = out or default_out(path)
    if out.resolve() == path.resolve():
        raise TraceError(path, "the recovered copy must go to another file (--out)")
    if journal_path(path).exists() and spool_path(path).exists():
        return _rebuild(path, out)
    scan = scan_mcap(path, salvage=True)
    if not scan.channels and not scan.metadata and not scan.attachments:
        raise TraceError(path, "nothing to recover: no complete chunk, channel, metadata or "
                         f"attachment before the cut ({'; '.join(scan.problems)})")
    rec = Recovery(path, out, problems=list(scan.problems), source_bytes=scan.size,
                   good_bytes=scan.good_until, was_finished=scan.finished,
                   origin_ns=_origin(scan))
    _write(scan, out, rec)
    return rec


def _rebuild(path: Path, out: Path) -> Recovery:
    """The run left its journal and spool (its recorder died, or the harness): the trace
    is written anew from them, which loses nothing the run had sent or spooled."""
    from hil.recorder import rebuild
    from plant_emulator.errors import RigError

    size = path.stat().st_size if path.exists() else 0
    meta = {"source": path.name, "source_bytes": str(size),
            "rebuilt_from": f"{journal_path(path).name}, {spool_path(path).name}",
            "problems": ""}
    try:
        rebuild(path, out, extra_metadata={RECOVERY_META_NAME: meta})
    except (RigError, ValueError, OSError, KeyError) as e:
        raise TraceError(path, f"cannot rebuild from the run's journal and spool: {e}") from e
    scan = scan_mcap(out)
    rec = Recovery(path, out, source_bytes=size, good_bytes=size, rebuilt=True,
                   origin_ns=_origin(scan))
    topics = {cid: c.topic for cid, c in scan.channels.items()}
    for m in scan.messages:
        t = topics[m.channel_id]
        rec.messages[t] += 1
        rec.last_log_time_ns[t] = max(rec.last_log_time_ns.get(t, 0), m.log_time)
    return rec


def _origin(scan: McapScan) -> int:
    meta = next((m.metadata for m in scan.metadata if m.name == META_NAME), {})
    try:
        return int(meta.get(TIME_ORIGIN_KEY, 0))
    except ValueError:
        return 0


def _write(scan: McapScan, out: Path, rec: Recovery) -> None:
    salvaged = sum(c.n_messages for c in scan.chunks if c.salvaged)
    rec.salvaged_messages = salvaged
    tmp = out.with_name(out.name + ".part")
    with tmp.open("wb") as f:
        w = Writer(f, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        h = scan.header
        w.start(profile=h.profile if h else "", library=h.library if h else "forcehil")
        # the writer numbers schemas and channels from 1 in registration order
        schema_ids: dict[int, int] = {0: 0}
        for sid in sorted(scan.schemas):
            s = scan.schemas[sid]
            schema_ids[sid] = w.register_schema(name=s.name, encoding=s.encoding, data=s.data)
        channel_ids: dict[int, int] = {}
        for cid in sorted(scan.channels):
            c = scan.channels[cid]
            channel_ids[cid] = w.register_channel(
                topic=c.topic, message_encoding=c.message_encoding,
                schema_id=schema_ids.get(c.schema_id, 0), metadata=dict(c.metadata))
        for m in scan.metadata:
            w.add_metadata(m.name, dict(m.metadata))
        recovery_meta = {
            "source": scan.path.name,
            "source_bytes": str(scan.size),
            "complete_bytes": str(scan.good_until),
            "salvaged_messages": str(salvaged),
            "problems": "; ".join(scan.problems),
        }
        w.add_metadata(RECOVERY_META_NAME, recovery_meta)
        for a in scan.attachments:
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        topics = {cid: c.topic for cid, c in scan.channels.items()}
        dropped = 0
        for m in scan.messages:
            new = channel_ids.get(m.channel_id)
            if new is None:  # its channel record was lost with the cut
                dropped += 1
                continue
            w.add_message(channel_id=new, log_time=m.log_time, data=m.data,
                          publish_time=m.publish_time, sequence=m.sequence)
            t = topics[m.channel_id]
            rec.messages[t] += 1
            rec.last_log_time_ns[t] = max(rec.last_log_time_ns.get(t, 0), m.log_time)
        if dropped:
            rec.problems.append(f"{dropped} messages dropped: their channel is unknown")
        w.finish()
    tmp.replace(out)
