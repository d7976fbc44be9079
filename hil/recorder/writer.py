"""RunRecorder: the MCAP trace of one run, written in tick order (format: hil.trace.format)."""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import json
import math
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, overload

import numpy as np
from mcap.opcode import Opcode

from hil.trace.format import (
    BUS_META_NAME,
    CHUNK_SIZE,
    DBC_ATTACHMENT,
    DECODED_MESSAGES,
    DRIVE_STATE_UNKNOWN,
    EVENT_SCHEMA,
    EVENTS_TOPIC,
    FRAME_SCHEMA_NAME,
    JSON_ENCODING,
    LIBRARY,
    LOG_LEVELS,
    LOG_SCHEMA,
    LOG_SCHEMA_NAME,
    LOG_TOPIC,
    LOOP_META_NAME,
    META_NAME,
    ROS1_ENCODING,
    ROS1_SCHEMA_ENCODING,
    TELEMETRY_FIELDS,
    TELEMETRY_SCHEMA_NAME,
    TELEMETRY_TOPIC,
    TIME_ORIGIN_KEY,
    TRUTH_FIELDS,
    TRUTH_SCHEMA_NAME,
    TRUTH_TOPIC,
    VERDICT_SCHEMA,
    VERDICTS_TOPIC,
    ZSTD_LEVEL,
    decoded_schema,
    decoded_schema_name,
    decoded_topic,
    frames_topic,
    stamp,
)
from hil.trace.mcapwrite import (
    MSG_HEADER,
    MSG_HEADER_SIZE,
    MSG_LOG_TIME_AT,
    MSG_PUBLISH_TIME_AT,
    FixedPart,
    McapBlockWriter,
    Part,
    SerializedPart,
    merge_parts,
    record_dtype,
)
from hil.trace.ros1 import (
    FRAME_SCHEMA_TEXT,
    TELEMETRY_DTYPE,
    TELEMETRY_SCHEMA_TEXT,
    TRUTH_DTYPE,
    TRUTH_SCHEMA_TEXT,
    frame_dtype,
)
from plant_emulator.lockstep import (
    DRIVE_MESSAGES,
    Frame,
    TickRecord,
)
from protocols import DBC_PATH, frame_id
from protocols.codec import MessageCodec
from protocols.errframes import EFF_FLAG, EFF_MASK, ERR_FLAG, RTR_FLAG, describe_error

WRITER_NICE = 10


@dataclass
class FrameBlock:
    """Frames of a block as columns (SIL builds them so; a list of Frame converts)."""

    tick: np.ndarray  # int64, non-decreasing
    wall_ns: np.ndarray  # int64
    can_id: np.ndarray  # int64, with the SocketCAN flag bits
    dlc: np.ndarray  # int64, data length (at most 8)
    data: np.ndarray  # uint8 (n, 8), zero past dlc
    direction: np.ndarray  # uint8, TX or RX

    def __len__(self) -> int:
        return len(self.tick)

    @staticmethod
    def of(frames: Sequence[Frame]) -> FrameBlock:
        n = len(frames)
        data = np.zeros((n, 8), dtype=np.uint8)
        dlc = np.fromiter((len(f.data) for f in frames), dtype=np.int64, count=n)
        if n and dlc.max() > 8:
            i = int(np.argmax(dlc))
            raise ValueError(f"frame 0x{frames[i].can_id:x} at tick {frames[i].tick}: "
                             f"{dlc[i]} data bytes, a trace frame holds at most 8")
        if n:
            flat = b"".join(f.data.ljust(8, b"\0") for f in frames)
            data[:] = np.frombuffer(flat, dtype=np.uint8).reshape(n, 8)
        return FrameBlock(np.fromiter((f.tick for f in frames), np.int64, n),
                          np.fromiter((f.wall_ns for f in frames), np.int64, n),
                          np.fromiter((f.can_id for f in frames), np.int64, n), dlc, data,
                          np.fromiter((f.direction for f in frames), np.uint8, n))


class TelemetryRows(Mapping[int, dict[str, float]]):
    """tick -> telemetry fields, as the recorder assembled them; built on first use (a SIL
    run has a row per tick and nobody asks)."""

    def __init__(self, rows: dict[int, dict[str, float]],
                 blocks: list[tuple[np.ndarray, np.ndarray]]) -> None:
        self._rows, self._blocks = rows, blocks
        self._all: dict[int, dict[str, float]] | None = None

    def _get(self) -> dict[int, dict[str, float]]:
        if self._all is None:
            out: dict[int, dict[str, float]] = {}
            for ticks, vals in self._blocks:
                for t, v in zip(ticks.tolist(), vals.tolist(), strict=True):
                    out[t] = dict(zip(TELEMETRY_FIELDS, v, strict=True))
            out.update(self._rows)
            self._all = dict(sorted(out.items()))
        return self._all

    def __getitem__(self, k: int) -> dict[str, float]:
        return self._get()[k]

    def __iter__(self) -> Iterator[int]:
        return iter(self._get())

    def __len__(self) -> int:
        return len(self._get())


class _Payloads(Sequence[bytes]):
    """A block's payloads of one channel, cut from the records only when asked for: a tap
    thins a block to a few per cent (or drops it with no viewer), and cutting every
    message would cost the writer as much as writing it."""

    def __init__(self, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> None:
        self._buf, self._starts, self._ends = buf, starts, ends

    def __len__(self) -> int:
        return len(self._starts)

    @overload
    def __getitem__(self, i: int) -> bytes: ...
    @overload
    def __getitem__(self, i: slice) -> list[bytes]: ...
    def __getitem__(self, i: int | slice) -> bytes | list[bytes]:
        if isinstance(i, slice):
            return [self._buf[a:b].tobytes() for a, b in
                    zip(self._starts[i].tolist(), self._ends[i].tolist(), strict=True)]
        return self._buf[int(self._starts[i]):int(self._ends[i])].tobytes()


class RunRecorder:
    """The trace of one run. ``tap`` (None, or an object with ``channel`` and ``messages``)
    sees every channel as it is registered and every message as it leaves for the file.
    ``keep_telemetry`` False: the decoded telemetry is written but not kept for result()
    (40 B a tick; a SIL run's specs take it from its own columns)."""

    def __init__(self, path: Path, *, bus: str, node_id: int, period_s: float,
                 metadata: dict[str, str], attachments: dict[str, bytes],
                 origin_ns: int | None = None, tap: Any = None,
                 keep_telemetry: bool = True) -> None:
        self.path = path
        self.keep_telemetry = keep_telemetry
        self.bus_name = bus
        self.period_ns = period_s * 1e9
        self.period_s = period_s
        self.origin_ns = time.time_ns() if origin_ns is None else origin_ns
        self.tap: Any = tap  # hil.live.LiveTap: told of each channel as it is registered
        self._f: IO[bytes] = path.open("wb")
        self._w = McapBlockWriter(self._f, library=LIBRARY, chunk_size=CHUNK_SIZE,
                                  zstd_level=ZSTD_LEVEL)
        self._seq: dict[int, int] = {}
        self._ch: dict[str, int] = {}
        self._topics: dict[str, str] = {}
        self._open = True
        self.counts: dict[str, int] = {}
        self.frames_by_id: dict[int, int] = {}
        self._frontier = 0  # the latest log time written
        self._pending: list[tuple[int, int, str, dict[str, Any]]] = []
        self._order = itertools.count()
        self._frame_dtype = frame_dtype(bus)

        self._reg("frames", frames_topic(bus), ROS1_ENCODING, FRAME_SCHEMA_NAME,
                  ROS1_SCHEMA_ENCODING, FRAME_SCHEMA_TEXT.encode())
        self._codecs = {frame_id(m, node_id): MessageCodec(m, node_id)
                        for m in (*DRIVE_MESSAGES, "SENSOR", "COMMAND")}
        for m in DECODED_MESSAGES:
            self._reg_json(m, decoded_topic(bus, m), decoded_schema_name(m),
                           decoded_schema(m, [s.name for s in MessageCodec(m).signals]))
        self._reg("truth", TRUTH_TOPIC, ROS1_ENCODING, TRUTH_SCHEMA_NAME, ROS1_SCHEMA_ENCODING,
                  TRUTH_SCHEMA_TEXT.encode())
        self._reg("telemetry", TELEMETRY_TOPIC, ROS1_ENCODING, TELEMETRY_SCHEMA_NAME,
                  ROS1_SCHEMA_ENCODING, TELEMETRY_SCHEMA_TEXT.encode())
        self._reg_json("events", EVENTS_TOPIC, EVENT_SCHEMA["title"], EVENT_SCHEMA)
        self._reg_json("verdicts", VERDICTS_TOPIC, VERDICT_SCHEMA["title"], VERDICT_SCHEMA)
        self._reg_json("log", LOG_TOPIC, LOG_SCHEMA_NAME, LOG_SCHEMA)

        self._w.add_metadata(META_NAME, {**metadata, TIME_ORIGIN_KEY: str(self.origin_ns)})
        now = time.time_ns()
        self._w.add_attachment(now, 0, DBC_ATTACHMENT, "text/plain", DBC_PATH.read_bytes())
        for name, data in attachments.items():
            self._w.add_attachment(now, 0, name, "application/toml", data)

        self._decoded_ids = {i for i, c in self._codecs.items() if c.name not in
                             ("SENSOR", "ACTUATION")}
        self._tel_ids = {i: c for i, c in self._codecs.items()
                         if c.name in ("TELEMETRY_FORCE", "TELEMETRY_CTRL")}
        self.last_s = 0.0
        self.last_log_s = 0.0
        self.error_frames = 0
        self._tel: dict[int, dict[str, float]] = {}
        self._tel_blocks: list[tuple[np.ndarray, np.ndarray]] = []
        self._tel_done_until = -1  # every tick of _tel_blocks is at most this
        self.status: list[tuple[int, dict[str, float]]] = []
        self.counters: dict[str, float] = {}
        self.bus: dict[str, Any] | None = None  # the listener's figures, once it stopped
        self.loop: dict[str, int] | None = None

    # -- the two places where channels are made and messages leave ----------------------
    def _reg(self, key: str, topic: str, encoding: str, schema_name: str,
             schema_encoding: str, schema_data: bytes) -> None:
        sid = self._w.register_schema(schema_name, schema_encoding, schema_data)
        ch = self._w.register_channel(topic, encoding, sid)
        self._ch[key] = ch
        self.counts[topic] = 0
        self._topics[key] = topic
        if self.tap is not None:
            self.tap.channel(ch, topic, encoding, schema_name, schema_encoding, schema_data)

    def _emit(self, ch: int, log_ns: int, pub_ns: int, data: bytes) -> None:
        seq = self._seq.get(ch, 0)
        self._seq[ch] = seq + 1
        self._w.add_message(ch, log_ns, data, pub_ns, seq)
        if self.tap is not None:
            self.tap.messages(ch, [log_ns], [data])

    def _emit_block(self, buf: np.ndarray, chans: np.ndarray, times: np.ndarray,
                    sizes: np.ndarray) -> None:
        """Message records merged in log-time order (sequences already taken)."""
        self._w.add_records(buf, chans, times, sizes)
        if self.tap is not None:
            ends = np.cumsum(sizes)
            starts = ends - sizes + MSG_HEADER_SIZE
            for ch in np.unique(chans).tolist():
                sel = np.flatnonzero(chans == ch)
                self.tap.messages(ch, times[sel], _Payloads(buf, starts[sel], ends[sel]))

    def _reg_json(self, key: str, topic: str, name: str, schema: dict[str, Any]) -> None:
        self._reg(key, topic, JSON_ENCODING, name, "jsonschema", json.dumps(schema).encode())

    def set_tap(self, tap: Any) -> None:
        """Attach ``tap`` and tell it the channels registered so far."""
        self.tap = tap
        for key, ch in self._ch.items():
            s = self._w.schema_of(ch)
            tap.channel(ch, self._topics[key], self._w.encoding_of(ch), s.name, s.encoding,
                        s.data)

    # -- writing ---------------------------------------------------------------------
    def _put(self, key: str, log_ns: int, msg: dict[str, Any], pub_ns: int | None = None) -> None:
        # log times never go down across the file (a streaming reader sees the run in
        # order): a message that comes late is logged when it is written; its own fields
        # (tick, t_s) keep the time it speaks of
        log_ns = max(log_ns, self._frontier)
        self._frontier = log_ns
        self._emit(self._ch[key], log_ns, log_ns if pub_ns is None else pub_ns,
                   json.dumps(msg, separators=(",", ":")).encode())
        self.counts[self._topics[key]] += 1

    def _later(self, key: str, log_ns: int, msg: dict[str, Any]) -> None:
        """Events, logs, verdicts: written when the ticks before them have been."""
        heapq.heappush(self._pending, (log_ns, next(self._order), key, msg))

    def _emit_until(self, ns: float) -> None:
        pending = self._pending
        while pending and pending[0][0] <= ns:
            log_ns, _, key, msg = heapq.heappop(pending)
            self._put(key, log_ns, msg)

    def tick_ns(self, tick: int) -> int:
        """The log time of a tick: the run's origin on the wall clock + virtual time."""
        return self.origin_ns + round(tick * self.period_ns)

    def _ticks_ns(self, ticks: np.ndarray) -> np.ndarray:
        return self.origin_ns + np.rint(ticks * self.period_ns).astype(np.int64)

    def write_block(self, frames: Sequence[Frame] | FrameBlock, r: TickRecord) -> None:
        """Frames and plant truth merged in tick order, so that every chunk, and so every
        prefix a crash leaves behind, holds all topics up to its time.

        The per-tick messages are serialized as numpy records and merged by a stable
        sort on their place in the old one-by-one order: frame i at i, what decoding
        frame i writes (telemetry, decoded messages, an error's event) at i + 1/2, the
        truth of tick k after the frames of tick k, a pending event or log line before
        the first message at or after its time."""
        fb = frames if isinstance(frames, FrameBlock) else FrameBlock.of(frames)
        nf = len(fb)
        ticks = np.asarray(r.tick, dtype=np.int64)
        nt = len(ticks)
        if nf == 0 and nt == 0:
            return
        f0 = self._frontier
        t_f = np.maximum(self._ticks_ns(fb.tick), f0)
        t_t = np.maximum(self._ticks_ns(ticks), f0)
        pos_f = np.arange(nf, dtype=np.float64)
        # the truths after frame r - 1 (before frame r) spread over (r - 0.4, r - 0.1), in
        # tick order, so that every bulk message has a place of its own
        after = np.searchsorted(fb.tick, ticks, side="right")
        first = np.searchsorted(after, after, side="left")
        size = np.searchsorted(after, after, side="right") - first
        pos_t = after - 0.4 + 0.3 * (np.arange(nt) - first) / size

        # frames: counts, then decoding (telemetry vectorized, the rare rest one by one)
        ids, n_id = _counts(fb.can_id)
        by_id = self.frames_by_id
        for cid, k in zip(ids.tolist(), n_id.tolist(), strict=True):
            by_id[cid] = by_id.get(cid, 0) + k
        singles: list[tuple[float, int, int, int, bytes]] = []  # place, chan, log, pub, data
        self._block_singles = singles
        tel_pos, tel_ticks, tel_vals = self._telemetry(fb, t_f)
        for i in np.flatnonzero((fb.can_id & ERR_FLAG) != 0).tolist():
            # what the controller said goes on the events topic, where a reader looks
            t = int(t_f[i])
            self.error_frames += 1
            self._single("events", i + 0.5, t, t, {
                "t_s": (t - self.origin_ns) / 1e9, "kind": "can_error",
                "label": describe_error(int(fb.can_id[i]), fb.data[i, :fb.dlc[i]].tobytes())})
        for cid in self._decoded_ids:
            if cid not in self._tel_ids:
                self._decoded_block(cid, fb, t_f)

        # pending events and log lines up to the block's last time (that of the message
        # placed last: a frame and a truth never share a place)
        last = int(t_f[-1] if nt == 0 or (nf and pos_f[-1] > pos_t[-1]) else t_t[-1])
        pending = self._pending
        if pending and pending[0][0] <= last:  # the bulk messages in place order
            bulk_pos = np.concatenate([pos_f, pos_t])
            bulk_t = np.concatenate([t_f, t_t])
            o = np.argsort(bulk_pos, kind="stable")
            bulk_pos, bulk_t = bulk_pos[o], bulk_t[o]
        while pending and pending[0][0] <= last:
            log_ns, _, key, msg = heapq.heappop(pending)
            j = int(np.searchsorted(bulk_t, log_ns, side="left"))
            # before the first message at or after its time, after the one before that and
            # what its frame made (at frame + 1/2)
            at = bulk_pos[j] - (0.05 if j == 0 else min(0.05, (bulk_pos[j] - bulk_pos[j - 1])
                                                        / 4))
            self._single(key, at, max(log_ns, f0), None, msg)

        # the records, each built once where it goes
        ch_f, ch_t, ch_tel = self._ch["frames"], self._ch["truth"], self._ch["telemetry"]
        parts: list[Part] = [self._frame_part(fb, t_f, pos_f, ch_f),
                             self._truth_part(r, ticks, t_t, pos_t, ch_t),
                             self._telemetry_part(tel_ticks, tel_vals, t_f, tel_pos, ch_tel)]
        if singles:  # of two at one place, the one made first goes first
            singles.sort(key=lambda x: x[0])  # stable; sequences then follow file order
            recs_s = [MSG_HEADER.pack(Opcode.MESSAGE, 22 + len(data), chan,
                                      self._next_seq(chan), log, pub) + data
                      for _pos, chan, log, pub, data in singles]
            parts.append(SerializedPart(b"".join(recs_s), np.array([x[0] for x in singles]),
                                        np.array([x[1] for x in singles], np.int64),
                                        np.array([x[2] for x in singles], np.int64),
                                        np.array([len(b) for b in recs_s], np.int64)))
        self._merge(parts)
        self._block_singles = []
        self._frontier = max(f0, *(int(t.max()) for t in (t_f, t_t) if len(t)))
        if nt:
            self.last_s = int(ticks[-1]) * self.period_s
        self.counts[self._topics["frames"]] += nf
        self.counts[self._topics["truth"]] += nt
        self.counts[self._topics["telemetry"]] += len(tel_ticks)

    def _next_seq(self, ch: int, n: int = 1) -> int:
        seq = self._seq.get(ch, 0)
        self._seq[ch] = seq + n
        return seq

    def _single(self, key: str, pos: float, log: int, pub: int | None,
                msg: dict[str, Any]) -> None:
        self._block_singles.append((pos, self._ch[key], log, log if pub is None else pub,
                                    json.dumps(msg, separators=(",", ":")).encode()))
        self.counts[self._topics[key]] += 1

    def _merge(self, parts: list[Part]) -> None:
        """The parts' messages in the file by place (stable); merged in one buffer first
        only for a tap, which is handed each channel's payloads of the block."""
        if self.tap is None:
            self._w.add_parts(parts)
        else:
            self._emit_block(*merge_parts(parts))

    def _frame_part(self, fb: FrameBlock, t_f: np.ndarray, pos: np.ndarray, ch: int
                    ) -> FixedPart:
        n = len(fb)
        sec, nsec = np.divmod(t_f, 1_000_000_000)
        cid = fb.can_id
        return _fixed_part(record_dtype(self._frame_dtype), ch, self._next_seq(ch, n), pos,
                           t_f, fb.wall_ns,
                           {"frame_id_len": len(self.bus_name.encode()),
                            "frame_id": self.bus_name.encode()},
                           {"sec": sec, "nsec": nsec, "id": cid & EFF_MASK,
                            "is_rtr": (cid & RTR_FLAG) != 0,
                            "is_extended": (cid & EFF_FLAG) != 0,
                            "is_error": (cid & ERR_FLAG) != 0,
                            "dlc": fb.dlc, "data": fb.data})

    def _truth_part(self, r: TickRecord, ticks: np.ndarray, t_t: np.ndarray, pos: np.ndarray,
                    ch: int) -> FixedPart:
        n = len(ticks)
        cols: dict[str, np.ndarray] = {"tick": ticks, "t_s": ticks * self.period_s}
        for f in TRUTH_FIELDS:
            cols[f] = np.asarray(getattr(r, f), dtype=np.float64)
        cols["in_contact"] = np.asarray(r.in_contact, dtype=bool)
        consts: dict[str, Any] = {}
        if len(r.drive_state) == n:
            cols["drive_state"] = np.asarray(r.drive_state)
        else:
            consts["drive_state"] = DRIVE_STATE_UNKNOWN
        return _fixed_part(record_dtype(TRUTH_DTYPE), ch, self._next_seq(ch, n), pos, t_t,
                           t_t, consts, cols)

    def _telemetry_part(self, ticks: np.ndarray, vals: np.ndarray, t_f: np.ndarray,
                        at: np.ndarray, ch: int) -> FixedPart:
        n = len(ticks)
        times = t_f[at.astype(np.int64)] if n else np.zeros(0, np.int64)
        cols = {"tick": ticks, "t_s": ticks * self.period_s}
        for k, f in enumerate(TELEMETRY_FIELDS):
            cols[f] = vals[:, k]
        return _fixed_part(record_dtype(TELEMETRY_DTYPE), ch, self._next_seq(ch, n), at + 0.5,
                           times, times, {}, cols)

    def _telemetry(self, fb: FrameBlock, t_f: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The telemetry rows that frames of this block complete: (index of the frame that
        completes each, its tick, its fields). A TELEMETRY_* frame carries the low 16 bits of
        its tick and arrives at most a few ticks after it was computed."""
        groups = []
        for g, (cid, codec) in enumerate(self._tel_ids.items()):
            sel = np.flatnonzero((fb.can_id == cid) & (fb.dlc == codec.length))
            if codec.e2e is not None and len(sel):
                ok = [codec.e2e_problem(fb.data[i, :codec.length].tobytes()) is None
                      for i in sel.tolist()]
                sel = sel[np.asarray(ok, dtype=bool)]
            # the rows picked as 8-byte words: one index a frame, not eight
            vals = codec.decode_many(np.ascontiguousarray(fb.data).view("<u8")[sel].view(np.uint8))
            lo = vals.pop("tick_lo").astype(np.int64)
            ticks = fb.tick[sel]
            full = ticks - ((ticks - lo) & 0xFFFF)
            groups.append((g, sel, full, vals))
        paired = self._telemetry_paired(groups)
        if paired is not None:
            return paired
        idx = np.concatenate([s for _, s, _, _ in groups])
        full = np.concatenate([f for _, _, f, _ in groups])
        empty = (np.zeros(0), np.zeros(0, np.int64), np.zeros((0, len(TELEMETRY_FIELDS))))
        if len(idx) == 0:
            return empty
        order = np.argsort(idx, kind="stable")
        gid = np.concatenate([np.full(len(s), g) for g, s, _, _ in groups])[order]
        idx, full = idx[order], full[order]
        cols = {f: np.concatenate([v[f] if f in v else np.full(len(s), np.nan)
                                   for _, s, _, v in groups])[order]
                for f in TELEMETRY_FIELDS}
        key = np.sort(full * 2 + gid)
        simple = (bool(np.all(key[1:] != key[:-1])) and len(self._tel_ids) == 2
                  and int(full.min()) > self._tel_done_until
                  and not (self._tel and any(t in self._tel for t in set(full.tolist()))))
        if not simple:  # a repeated or late frame: the row logic one frame at a time
            return self._telemetry_slow(idx, full, cols)
        # each tick's row is complete at the later of its two frames
        o = np.lexsort((idx, full))
        fs, is_ = full[o], idx[o]
        pair = np.flatnonzero(fs[1:] == fs[:-1])  # o[pair], o[pair + 1]: one tick's frames
        a, b = o[pair], o[pair + 1]
        vals = np.empty((len(pair), len(TELEMETRY_FIELDS)))
        for k, f in enumerate(TELEMETRY_FIELDS):
            c = cols[f]
            vals[:, k] = np.where(np.isnan(c[a]), c[b], c[a])
        done_at = is_[pair + 1]
        emit = np.argsort(done_at, kind="stable")
        done_ticks = fs[pair][emit]
        # a tick with one frame only waits in _tel for the other
        lone = np.ones(len(fs), bool)
        lone[pair], lone[pair + 1] = False, False
        for j in np.flatnonzero(lone).tolist():
            i = o[j]
            self._tel[int(fs[j])] = {f: float(cols[f][i]) for f in TELEMETRY_FIELDS
                                     if not np.isnan(cols[f][i])}
        if len(done_ticks):
            if self.keep_telemetry:
                self._tel_blocks.append((done_ticks, vals[emit]))
            self._tel_done_until = max(self._tel_done_until, int(done_ticks.max()))
        return done_at[emit].astype(np.float64), done_ticks, vals[emit]

    def _telemetry_paired(self, groups: list[tuple[int, np.ndarray, np.ndarray,
                                                    dict[str, np.ndarray]]]
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The usual block: both frames of every tick once, in tick order, no tick waiting
        from before, each field in one of them. Each row is then complete at the later of
        its two frames, in frame order: no sort. None for any other block."""
        if len(groups) != 2 or self._tel:
            return None
        (_, s0, f0, v0), (_, s1, f1, v1) = groups
        if (len(f0) != len(f1) or len(f0) == 0 or not np.array_equal(f0, f1)
                or int(f0[0]) <= self._tel_done_until
                or not bool(np.all(f0[1:] > f0[:-1]))
                or set(v0) & set(v1) or set(v0) | set(v1) != set(TELEMETRY_FIELDS)):
            return None
        vals = np.empty((len(f0), len(TELEMETRY_FIELDS)))
        for k, f in enumerate(TELEMETRY_FIELDS):
            vals[:, k] = v0[f] if f in v0 else v1[f]
        if self.keep_telemetry:
            self._tel_blocks.append((f0, vals))
        self._tel_done_until = int(f0[-1])
        return np.maximum(s0, s1).astype(np.float64), f0, vals

    def _telemetry_slow(self, idx: np.ndarray, full: np.ndarray, cols: dict[str, np.ndarray]
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows = self._tel
        for ticks, vals in self._tel_blocks:  # back to one dict: rows may change again
            for t, v in zip(ticks.tolist(), vals.tolist(), strict=True):
                rows.setdefault(t, dict(zip(TELEMETRY_FIELDS, v, strict=True)))
        self._tel_blocks.clear()
        at, ticks_out, vals_out = [], [], []
        for j, (i, t) in enumerate(zip(idx.tolist(), full.tolist(), strict=True)):
            row = rows.setdefault(t, {})
            row.update({f: float(cols[f][j]) for f in TELEMETRY_FIELDS
                        if not np.isnan(cols[f][j])})
            if all(f in row for f in TELEMETRY_FIELDS):
                at.append(i)
                ticks_out.append(t)
                vals_out.append([row[f] for f in TELEMETRY_FIELDS])
        return (np.asarray(at, np.float64), np.asarray(ticks_out, np.int64),
                np.asarray(vals_out, np.float64).reshape(-1, len(TELEMETRY_FIELDS)))

    def _decoded_block(self, cid: int, fb: FrameBlock, t_f: np.ndarray) -> None:
        """The decoded topic of one message (COMMAND, STATUS, ...): its frames of the block
        decoded at once, each as the JSON {"tick": ..., signals...} it always was."""
        codec = self._codecs[cid]
        sel = np.flatnonzero((fb.can_id == cid) & (fb.dlc == codec.length))
        if len(sel) == 0:
            return
        if codec.e2e is not None:  # the drive takes no such frame: it stays raw only
            ok = [codec.e2e_problem(fb.data[i, :codec.length].tobytes()) is None
                  for i in sel.tolist()]
            sel = sel[np.asarray(ok, dtype=bool)]
        cols = codec.decode_many(fb.data[sel])
        names = [s.name for s in codec.signals]
        values = [cols[s.name].astype(np.int64).tolist() if s.is_int else cols[s.name].tolist()
                  for s in codec.signals]
        ticks = fb.tick[sel].tolist()
        # json.dumps spells a float as repr does; a template is five times cheaper
        tmpl = '{"tick":%d,' + ",".join(f'"{n}":%r' for n in names) + "}"
        ch = self._ch[codec.name]
        rows = [dict(zip(names, v, strict=True)) for v in zip(*values, strict=True)]
        for i, t, pub, tick, v in zip(sel.tolist(), t_f[sel].tolist(),
                                      fb.wall_ns[sel].tolist(), ticks,
                                      zip(*values, strict=True), strict=True):
            self._block_singles.append((i + 0.5, ch, t, pub, (tmpl % (tick, *v)).encode()))
        self.counts[self._topics[codec.name]] += len(rows)
        if codec.name == "STATUS":
            self.status.extend(zip(ticks, rows, strict=True))
        elif codec.name == "STATUS_COUNTERS" and rows:
            self.counters = rows[-1]

    def event(self, t_s: float, kind: str, label: str) -> None:
        self._later("events", self.origin_ns + round(t_s * 1e9),
                    {"t_s": t_s, "kind": kind, "label": label})

    def log(self, t_s: float, level: str, message: str, name: str = "hil") -> None:
        self.last_log_s = max(self.last_log_s, t_s)
        ns = self.origin_ns + round(t_s * 1e9)
        self._later("log", ns, {"timestamp": stamp(ns), "level": LOG_LEVELS[level],
                              "message": message, "name": name, "file": "", "line": 0})

    def log_last(self, level: str, message: str) -> None:
        """A log line at the latest time written so far (log times never go back)."""
        self.log(max(self.last_s, self.last_log_s), level, message)

    def verdicts(self, t_s: float, rows: list[dict[str, Any]]) -> None:
        for row in rows:
            self._later("verdicts", self.origin_ns + round(t_s * 1e9), row)

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        self._w.add_metadata(name, values)

    def finish(self) -> RecorderResult:
        if self._open:
            self._open = False
            self._emit_until(math.inf)
            if self.bus is not None:
                self._w.add_metadata(BUS_META_NAME, {k: json.dumps(v)
                                                     for k, v in self.bus.items()})
            if self.loop is not None:
                self._w.add_metadata(LOOP_META_NAME, {k: str(v) for k, v in self.loop.items()})
            self._w.finish()
            self._f.close()
        return self.result()

    def result(self) -> RecorderResult:
        return RecorderResult(dict(self.counts), dict(self.frames_by_id),
                              TelemetryRows(self._tel, self._tel_blocks), self.status,
                              self.counters, self.bus)


def _counts(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values of ``a`` and how often each occurs (sorting: numpy's hashing
    unique is slower on a million ids)."""
    if len(a) == 0:
        return a, a
    if int(a.min()) >= 0 and int(a.max()) < 1 << 11:  # standard ids, no flags: no sort
        n = np.bincount(a)
        ids = np.flatnonzero(n)
        return ids, n[ids]
    s = np.sort(a)
    start = np.flatnonzero(np.concatenate([[True], s[1:] != s[:-1]]))
    return s[start], np.diff(np.append(start, len(s)))


def _fixed_part(rdt: np.dtype, ch: int, seq0: int, pos: np.ndarray, log: np.ndarray,
                pub: np.ndarray, consts: dict[str, Any], cols: dict[str, np.ndarray]
                ) -> FixedPart:
    """Message records of layout ``rdt`` (record_dtype): the payload fields in ``consts``
    the same for all, those in ``cols`` one value per message (cast to the field's type)."""
    tmpl = np.zeros(1, rdt)
    payload = rdt["p"]
    h = tmpl["h"]
    h["op"], h["len"], h["channel_id"] = Opcode.MESSAGE, 22 + payload.itemsize, ch
    for k, v in consts.items():
        tmpl["p"][k] = v
    fields = [(MSG_LOG_TIME_AT, np.ascontiguousarray(log, "<u8")),
              (MSG_PUBLISH_TIME_AT, np.ascontiguousarray(pub, "<u8"))]
    for k, v in cols.items():
        fdt, off = payload.fields[k][:2]
        c = np.ascontiguousarray(v, fdt.base)
        b = c.view(np.uint8).reshape(len(c), fdt.itemsize)
        if len(c) and _same_bytes(b):  # the same in every message (flags): in the template
            tmpl.view(np.uint8)[MSG_HEADER_SIZE + off:MSG_HEADER_SIZE + off + b.shape[1]] = b[0]
        else:
            fields.append((MSG_HEADER_SIZE + off, c))
    return FixedPart(tmpl.tobytes(), fields, pos, ch, log, seq0)


def _same_bytes(b: np.ndarray) -> bool:
    """Every row of b (n, w) the same bytes (a varying column mostly differs at once)."""
    if not (np.array_equal(b[-1], b[0]) and np.array_equal(b[len(b) // 2], b[0])):
        return False
    w = b.shape[1]
    words = b.view(f"<u{w}")[:, 0] if w in (1, 2, 4, 8) else b
    return bool((words == words[0]).all())


def rows_of(r: TickRecord, a: int, b: int) -> TickRecord:
    return TickRecord(**{f.name: getattr(r, f.name)[a:b] for f in dataclasses.fields(TickRecord)})


@dataclass
class RecorderResult:
    counts: dict[str, int]
    frames_by_id: dict[int, int]
    telemetry: Mapping[int, dict[str, float]]
    status: list[tuple[int, dict[str, float]]]
    counters: dict[str, float]
    bus: dict[str, Any] | None = None  # BusTimeline.summary() when it listened on the bus


