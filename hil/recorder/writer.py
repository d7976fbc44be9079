"""RunRecorder: the MCAP trace of one run, written in tick order (format: hil.trace.format)."""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from hil.recorder.errframes import FLAGS, describe_error, split_id
from hil.trace.format import (
    BUS_META_NAME,
    DBC_ATTACHMENT,
    DECODED_MESSAGES,
    EVENT_SCHEMA,
    EVENTS_TOPIC,
    FRAME_SCHEMA,
    FRAME_SCHEMA_NAME,
    LOG_LEVELS,
    LOG_SCHEMA,
    LOG_SCHEMA_NAME,
    LOG_TOPIC,
    LOOP_META_NAME,
    META_NAME,
    TELEMETRY_FIELDS,
    TELEMETRY_SCHEMA_NAME,
    TELEMETRY_TOPIC,
    TRUTH_FIELDS,
    TRUTH_SCHEMA_NAME,
    TRUTH_TOPIC,
    VERDICT_SCHEMA,
    VERDICTS_TOPIC,
    decoded_schema,
    decoded_schema_name,
    decoded_topic,
    frames_topic,
    new_writer,
    stamp,
    telemetry_schema,
    truth_schema,
)
from plant_emulator.lockstep import (
    DRIVE_MESSAGES,
    Frame,
    TickRecord,
)
from protocols import DBC_PATH, drive_states, frame_id
from protocols.codec import MessageCodec

WRITER_NICE = 10


class RunRecorder:
    def __init__(self, path: Path, *, bus: str, node_id: int, period_s: float,
                 metadata: dict[str, str], attachments: dict[str, bytes],
                 tap: Any = None) -> None:
        self.path = path
        self.tap = tap  # hil.live.LiveTap: sees each channel and message as it is written
        self._tapped: dict[int, tuple[list[int], list[bytes]]] = {}
        self.bus = bus
        self.period_ns = period_s * 1e9
        self.period_s = period_s
        self._f: IO[bytes] = path.open("wb")
        self._w = new_writer(self._f)
        self._seq: dict[int, int] = {}
        self._ch: dict[str, int] = {}
        self._topics: dict[str, str] = {}
        self._open = True
        self.counts: dict[str, int] = {}
        self.frames_by_id: dict[int, int] = {}
        self._frontier = 0  # the latest log time written
        self._pending: list[tuple[int, int, str, dict[str, Any]]] = []
        self._order = itertools.count()

        self._reg("frames", frames_topic(bus), FRAME_SCHEMA_NAME, FRAME_SCHEMA)
        self._codecs = {frame_id(m, node_id): MessageCodec(m, node_id)
                        for m in (*DRIVE_MESSAGES, "SENSOR", "COMMAND")}
        for m in DECODED_MESSAGES:
            self._reg(m, decoded_topic(bus, m), decoded_schema_name(m),
                      decoded_schema(m, [s.name for s in MessageCodec(m).signals]))
        self._reg("truth", TRUTH_TOPIC, TRUTH_SCHEMA_NAME, truth_schema(drive_states()))
        self._reg("telemetry", TELEMETRY_TOPIC, TELEMETRY_SCHEMA_NAME, telemetry_schema())
        self._reg("events", EVENTS_TOPIC, EVENT_SCHEMA["title"], EVENT_SCHEMA)
        self._reg("verdicts", VERDICTS_TOPIC, VERDICT_SCHEMA["title"], VERDICT_SCHEMA)
        self._reg("log", LOG_TOPIC, LOG_SCHEMA_NAME, LOG_SCHEMA)

        self._w.add_metadata(META_NAME, metadata)
        now = time.time_ns()
        self._w.add_attachment(now, 0, DBC_ATTACHMENT, "text/plain", DBC_PATH.read_bytes())
        for name, data in attachments.items():
            self._w.add_attachment(now, 0, name, "application/toml", data)

        self._frame_tmpl = (
            '{"header":{"stamp":{"sec":%d,"nsec":%d},"frame_id":"' + bus + '"},"id":%d,'
            '"is_rtr":false,"is_extended":false,"is_error":false,"dlc":%d,"data":[%s]}')
        self._truth_tmpl = ('{"tick":%d,"t_s":%r,' + ",".join(f'"{f}":%r' for f in TRUTH_FIELDS)
                            + ',"in_contact":%s}')
        self._truth_state_tmpl = self._truth_tmpl[:-1] + ',"drive_state":%d}'
        self._decoded_ids = {i for i, c in self._codecs.items() if c.name not in
                             ("SENSOR", "ACTUATION")}
        self.last_s = 0.0
        self.last_log_s = 0.0
        self.error_frames = 0
        self._tel: dict[int, dict[str, float]] = {}
        self.status: list[tuple[int, dict[str, float]]] = []
        self.counters: dict[str, float] = {}
        self.bus: dict[str, Any] | None = None  # the listener's figures, once it stopped
        self.loop: dict[str, int] | None = None

    # -- writing ---------------------------------------------------------------------
    def _reg(self, key: str, topic: str, name: str, schema: dict[str, Any]) -> None:
        data = json.dumps(schema).encode()
        sid = self._w.register_schema(name=name, encoding="jsonschema", data=data)
        self._ch[key] = self._w.register_channel(topic=topic, message_encoding="json",
                                                 schema_id=sid)
        if self.tap is not None:
            self.tap.channel(self._ch[key], topic, "json", name, "jsonschema", data)
        self.counts[topic] = 0
        self._topics[key] = topic

    def _put(self, key: str, log_ns: int, msg: dict[str, Any], pub_ns: int | None = None) -> None:
        # log times never go down across the file (a streaming reader sees the run in
        # order): a message that comes late is logged when it is written; its own fields
        # (tick, t_s) keep the time it speaks of
        log_ns = max(log_ns, self._frontier)
        self._frontier = log_ns
        ch = self._ch[key]
        seq = self._seq.get(ch, 0)
        self._seq[ch] = seq + 1
        data = json.dumps(msg, separators=(",", ":")).encode()
        self._w.add_message(channel_id=ch, log_time=log_ns, data=data,
                            publish_time=log_ns if pub_ns is None else pub_ns, sequence=seq)
        if self.tap is not None:
            self.tap.messages(ch, (log_ns,), (data,))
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
        return round(tick * self.period_ns)

    def write_block(self, frames: Sequence[Frame], r: TickRecord) -> None:
        """Frames and plant truth merged in tick order, so that every chunk, and so every
        prefix a crash leaves behind, holds all topics up to its time."""
        # The per-tick messages are formatted from templates: json.dumps of nested dicts
        # costs three times as much, and the recorder is the slowest part of a VM run.
        add = self._w.add_message if self.tap is None else self._tapped_add
        tick_ns = self.tick_ns
        ch_f, ch_t = self._ch["frames"], self._ch["truth"]
        seq_f, seq_t = self._seq.get(ch_f, 0), self._seq.get(ch_t, 0)
        by_id = self.frames_by_id
        frame_tmpl, truth_tmpl = self._frame_tmpl, self._truth_tmpl
        decoded = self._decoded_ids
        period = self.period_s
        pending = self._pending
        cols = [getattr(r, f) for f in TRUTH_FIELDS]
        ticks, contact = r.tick, r.in_contact
        states = r.drive_state if len(r.drive_state) == len(r) else None
        if states is not None:
            truth_tmpl = self._truth_state_tmpl
        n, i = len(frames), 0
        for j in range(len(r) + 1):
            k = ticks[j] if j < len(r) else None
            while i < n and (k is None or frames[i].tick <= k):
                fr = frames[i]
                i += 1
                t = tick_ns(fr.tick)
                if pending and pending[0][0] <= t:
                    self._emit_until(t)
                if t < self._frontier:  # never back in time (frames come in tick order)
                    t = self._frontier
                self._frontier = t  # what _put writes from here on is not earlier
                cid = fr.can_id
                if cid & FLAGS:  # extended, remote or error: rare, spelled out
                    self._flagged_frame(fr, t, seq_f)
                else:
                    add(ch_f, t, (frame_tmpl % (t // 1_000_000_000, t % 1_000_000_000, cid,
                                                len(fr.data), ",".join(map(str, fr.data)))
                                  ).encode(), fr.wall_ns, seq_f)
                seq_f += 1
                by_id[cid] = by_id.get(cid, 0) + 1
                if cid in decoded:
                    self._decoded(fr, t)
            if k is None:
                break
            t = tick_ns(k)
            if pending and pending[0][0] <= t:
                self._emit_until(t)
            if states is None:
                msg = truth_tmpl % (k, k * period, *[c[j] for c in cols],
                                    "true" if contact[j] else "false")
            else:
                msg = truth_tmpl % (k, k * period, *[c[j] for c in cols],
                                    "true" if contact[j] else "false", states[j])
            add(ch_t, t, msg.encode(), t, seq_t)
            seq_t += 1
        if len(r):
            self.last_s = ticks[-1] * period
            self._frontier = max(self._frontier, tick_ns(ticks[-1]))
        self._seq[ch_f], self._seq[ch_t] = seq_f, seq_t
        if self.tap is not None:
            for ch in list(self._tapped):
                self._tap_flush(ch)
        self.counts[self._topics["frames"]] += n
        self.counts[self._topics["truth"]] += len(r)

    def _tapped_add(self, ch: int, t: int, data: bytes, pub: int, seq: int) -> None:
        self._w.add_message(ch, t, data, pub, seq)
        times, datas = self._tapped.setdefault(ch, ([], []))
        times.append(t)
        datas.append(data)
        if len(times) >= 256:  # a SIL block is the whole run: the viewer gets it as it goes
            self._tap_flush(ch)

    def _tap_flush(self, ch: int) -> None:
        times, datas = self._tapped.pop(ch)
        self.tap.messages(ch, times, datas)

    def _flagged_frame(self, fr: Frame, t: int, seq: int) -> None:
        ident, ext, rtr, err = split_id(fr.can_id)
        doc = {"header": {"stamp": stamp(t), "frame_id": self.bus}, "id": ident,
               "is_rtr": rtr, "is_extended": ext, "is_error": err, "dlc": len(fr.data),
               "data": list(fr.data)}
        data = json.dumps(doc, separators=(",", ":")).encode()
        # through the tap's batch of the block, so the viewer gets the frames in order
        add = self._w.add_message if self.tap is None else self._tapped_add
        add(self._ch["frames"], t, data, fr.wall_ns, seq)
        if err:  # what the controller said goes on the events topic, where a reader looks
            self.error_frames += 1
            self._put("events", t, {"t_s": t / 1e9, "kind": "can_error",
                                    "label": describe_error(fr.can_id, fr.data)})

    def _decoded(self, fr: Frame, t: int) -> None:
        codec = self._codecs[fr.can_id]
        if len(fr.data) != codec.length or codec.e2e_problem(fr.data) is not None:
            return  # the drive takes no such frame: it stays in the raw frames only
        vals = codec.decode(fr.data)
        name = codec.name
        if name in ("TELEMETRY_FORCE", "TELEMETRY_CTRL"):
            # the frame carries the low 16 bits of its tick; it arrives at most a few
            # ticks after it was computed
            full = fr.tick - ((fr.tick - int(vals["tick_lo"])) & 0xFFFF)
            row = self._tel.setdefault(full, {})
            row.update({k: v for k, v in vals.items() if k != "tick_lo"})
            if all(f in row for f in TELEMETRY_FIELDS):
                self._put("telemetry", self.tick_ns(full), {
                    "tick": full, "t_s": full * self.period_s,
                    **{f: row[f] for f in TELEMETRY_FIELDS}})
            return
        self._put(name, t, {"tick": fr.tick, **vals}, fr.wall_ns)
        if name == "STATUS":
            self.status.append((fr.tick, vals))
        elif name == "STATUS_COUNTERS":
            self.counters = vals

    def event(self, t_s: float, kind: str, label: str) -> None:
        self._later("events", round(t_s * 1e9), {"t_s": t_s, "kind": kind, "label": label})

    def log(self, t_s: float, level: str, message: str, name: str = "hil") -> None:
        self.last_log_s = max(self.last_log_s, t_s)
        ns = round(t_s * 1e9)
        self._later("log", ns, {"timestamp": stamp(ns), "level": LOG_LEVELS[level],
                              "message": message, "name": name, "file": "", "line": 0})

    def log_last(self, level: str, message: str) -> None:
        """A log line at the latest time written so far (log times never go back)."""
        self.log(max(self.last_s, self.last_log_s), level, message)

    def verdicts(self, t_s: float, rows: list[dict[str, Any]]) -> None:
        for row in rows:
            self._later("verdicts", round(t_s * 1e9), row)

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
        return RecorderResult(dict(self.counts), dict(self.frames_by_id), self._tel,
                              self.status, self.counters, self.bus)



def rows_of(r: TickRecord, a: int, b: int) -> TickRecord:
    return TickRecord(**{f.name: getattr(r, f.name)[a:b] for f in dataclasses.fields(TickRecord)})


@dataclass
class RecorderResult:
    counts: dict[str, int]
    frames_by_id: dict[int, int]
    telemetry: dict[int, dict[str, float]]
    status: list[tuple[int, dict[str, float]]]
    counters: dict[str, float]
    bus: dict[str, Any] | None = None  # BusTimeline.summary() when it listened on the bus


