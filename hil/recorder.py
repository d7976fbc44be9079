"""The run recorder: decodes what crossed the bus and writes the MCAP trace as the run goes.

It runs in a process of its own (RecorderProcess), fed the plant truth in blocks of ticks
by the tick loop, so a run cut short leaves complete chunks behind, and it is finished on
every exit path. On a SocketCAN bus it records the frames itself: a listener that the
harness starts (firmware_c/tools/can_spool.c, like candump) spools every frame with the
kernel's receive time, so recording costs the tick loop nothing and the writer may lag
behind; the harness journals what it sends (hil/journal.py), so a recorder that dies costs
nothing either: the trace is written anew from the journal and the spool (rebuild()). Log time
is the harness's virtual time (tick x Ts): a frame goes in the last tick that started
before the kernel received it. Publish time is the frame's wall-clock (CLOCK_REALTIME)
receive time. Topics are documented in the README and kept stable.
"""

from __future__ import annotations

import atexit
import bisect
import contextlib
import dataclasses
import json
import multiprocessing as mp
import os
import queue
import signal
import struct
import subprocess
import threading
import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType, Writer

from hil.journal import JournalWriter, journal_path, read_journal, spool_path
from hil.signals import SIGNALS, RunSignals
from plant_emulator.errors import RigError
from plant_emulator.lockstep import (
    DRIVE_MESSAGES,
    LOOP_RX_MESSAGES,
    RX,
    TX,
    Frame,
    TickRecord,
)
from protocols import DBC_PATH, frame_id
from protocols.codec import MessageCodec

FRAME_SCHEMA = {
    "title": "can_msgs/Frame (field names as in ROS)",
    "type": "object",
    "properties": {
        "header": {"type": "object", "properties": {
            "stamp": {"type": "object", "properties": {
                "sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "frame_id": {"type": "string"}}},
        "id": {"type": "integer"},
        "is_rtr": {"type": "boolean"},
        "is_extended": {"type": "boolean"},
        "is_error": {"type": "boolean"},
        "dlc": {"type": "integer"},
        "data": {"type": "array", "items": {"type": "integer"}},
    },
    "required": ["header", "id", "is_rtr", "is_extended", "is_error", "dlc", "data"],
}

TRUTH_FIELDS = ("pos_m", "enc_pos_m", "vel_m_per_s", "current_a", "i_ref_a", "force_true_n",
                "force_cmd_n", "mass_kg")
TELEMETRY_FIELDS = ("force_hat_n", "dist_hat_n", "acc_ref_m_per_s2", "exec_time_us")
# the drive's state per tick (ACTUATION.state, held while none arrives); not every loop has it
TRUTH_OPTIONAL = ("drive_state",)
BUS_META_NAME = "forcehil.bus"
LOOP_META_NAME = "forcehil.loop"  # the tick loop's own counters, for `hil trace check`

# can_spool's file: a header, then fixed-size records (layout in can_spool.c)
SPOOL_MAGIC = b"FHSPOOL1"
SPOOL_HEAD = struct.Struct("<8sQ")
SPOOL_REC = np.dtype([("ts", "<u8"), ("can_id", "<u4"), ("drops", "<u4"), ("len", "u1"),
                      ("kind", "u1"), ("pad", "V6"), ("data", "V8")])
SPOOL_END = 1
CAN_ID_MASK = 0x1FFFFFFF

LOG_SCHEMA = {  # foxglove.Log
    "title": "foxglove.Log",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {
            "sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer"},
    },
}
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}


def _object_schema(title: str, fields: dict[str, str]) -> dict[str, Any]:
    return {"title": title, "type": "object",
            "properties": {k: {"type": t} for k, t in fields.items()},
            "required": list(fields)}


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


WRITER_NICE = 10


class RunRecorder:
    def __init__(self, path: Path, *, bus: str, node_id: int, period_s: float,
                 metadata: dict[str, str], attachments: dict[str, bytes]) -> None:
        self.path = path
        self.bus = bus
        self.period_ns = period_s * 1e9
        self.period_s = period_s
        self._f: IO[bytes] = path.open("wb")
        self._w = Writer(self._f, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
        self._w.start(profile="", library="forcehil")
        self._seq: dict[int, int] = {}
        self._ch: dict[str, int] = {}
        self._topics: dict[str, str] = {}
        self._open = True
        self.counts: dict[str, int] = {}
        self.frames_by_id: dict[int, int] = {}

        self._reg("frames", f"/can/{bus}/frames", "can_msgs/Frame", FRAME_SCHEMA)
        self._codecs = {frame_id(m, node_id): MessageCodec(m)
                        for m in (*DRIVE_MESSAGES, "SENSOR", "COMMAND")}
        for m in ("COMMAND", "STATUS", "STATUS_COUNTERS"):
            codec = MessageCodec(m)
            self._reg(m, f"/can/{bus}/decoded/{m}", f"forcehil.{m}", _object_schema(
                f"forcehil.{m}", {"tick": "integer", **{s.name: "number"
                                                         for s in codec.signals}}))
        truth_schema = _object_schema(
            "forcehil.PlantTruth", {"tick": "integer", "t_s": "number",
                                    **dict.fromkeys(TRUTH_FIELDS, "number"),
                                    "in_contact": "boolean"})
        truth_schema["properties"]["drive_state"] = {
            "type": "integer", "description": "0 BOOT, 1 IDLE, 2 ENABLED, 3 FAULT"}
        self._reg("truth", "/plant/truth", "forcehil.PlantTruth", truth_schema)
        self._reg("telemetry", "/drive/telemetry", "forcehil.DriveTelemetry", _object_schema(
            "forcehil.DriveTelemetry", {"tick": "integer", "t_s": "number",
                                        **dict.fromkeys(TELEMETRY_FIELDS, "number")}))
        self._reg("events", "/scenario/events", "forcehil.Event", _object_schema(
            "forcehil.Event", {"t_s": "number", "kind": "string", "label": "string"}))
        self._reg("verdicts", "/hil/verdicts", "forcehil.Verdict", _object_schema(
            "forcehil.Verdict", {"name": "string", "kind": "string", "signal": "string",
                                 "value": "number", "unit": "string", "limit": "string",
                                 "outcome": "string", "detail": "string"}))
        # value may be null when UNSET
        self._reg("log", "/hil/log", "foxglove.Log", LOG_SCHEMA)

        self._w.add_metadata("forcehil", metadata)
        now = time.time_ns()
        self._w.add_attachment(now, 0, "forcehil.dbc", "text/plain", DBC_PATH.read_bytes())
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
        self._tel: dict[int, dict[str, float]] = {}
        self.status: list[tuple[int, dict[str, float]]] = []
        self.counters: dict[str, float] = {}
        self.bus: dict[str, Any] | None = None  # the listener's figures, once it stopped
        self.loop: dict[str, int] | None = None

    # -- writing ---------------------------------------------------------------------
    def _reg(self, key: str, topic: str, name: str, schema: dict[str, Any]) -> None:
        if key == "verdicts":
            schema["properties"]["value"] = {"type": ["number", "null"]}
        sid = self._w.register_schema(name=name, encoding="jsonschema",
                                      data=json.dumps(schema).encode())
        self._ch[key] = self._w.register_channel(topic=topic, message_encoding="json",
                                                 schema_id=sid)
        self.counts[topic] = 0
        self._topics[key] = topic

    def _put(self, key: str, log_ns: int, msg: dict[str, Any], pub_ns: int | None = None) -> None:
        ch = self._ch[key]
        seq = self._seq.get(ch, 0)
        self._seq[ch] = seq + 1
        self._w.add_message(channel_id=ch, log_time=log_ns,
                            data=json.dumps(msg, separators=(",", ":")).encode(),
                            publish_time=log_ns if pub_ns is None else pub_ns, sequence=seq)
        self.counts[self._topics[key]] += 1

    def tick_ns(self, tick: int) -> int:
        return round(tick * self.period_ns)

    def write_frames(self, new: Sequence[Frame]) -> None:
        self.write_block(new, TickRecord())

    def write_ticks(self, r: TickRecord) -> None:
        self.write_block([], r)

    def write_block(self, frames: Sequence[Frame], r: TickRecord) -> None:
        """Frames and plant truth merged in tick order, so that every chunk, and so every
        prefix a crash leaves behind, holds all topics up to its time."""
        # The per-tick messages are formatted from templates: json.dumps of nested dicts
        # costs three times as much, and the recorder is the slowest part of a VM run.
        add = self._w.add_message
        tick_ns = self.tick_ns
        ch_f, ch_t = self._ch["frames"], self._ch["truth"]
        seq_f, seq_t = self._seq.get(ch_f, 0), self._seq.get(ch_t, 0)
        by_id = self.frames_by_id
        frame_tmpl, truth_tmpl = self._frame_tmpl, self._truth_tmpl
        decoded = self._decoded_ids
        period = self.period_s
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
                cid = fr.can_id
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
        self._seq[ch_f], self._seq[ch_t] = seq_f, seq_t
        self.counts[self._topics["frames"]] += n
        self.counts[self._topics["truth"]] += len(r)

    def _decoded(self, fr: Frame, t: int) -> None:
        codec = self._codecs[fr.can_id]
        if len(fr.data) != codec.length:
            return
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
        self._put("events", round(t_s * 1e9), {"t_s": t_s, "kind": kind, "label": label})

    def log(self, t_s: float, level: str, message: str, name: str = "hil") -> None:
        self.last_log_s = max(self.last_log_s, t_s)
        ns = round(t_s * 1e9)
        self._put("log", ns, {"timestamp": _stamp(ns), "level": LOG_LEVELS[level],
                              "message": message, "name": name, "file": "", "line": 0})

    def log_last(self, level: str, message: str) -> None:
        """A log line at the latest time written so far (log times never go back)."""
        self.log(max(self.last_s, self.last_log_s), level, message)

    def verdicts(self, t_s: float, rows: list[dict[str, Any]]) -> None:
        for row in rows:
            self._put("verdicts", round(t_s * 1e9), row)

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        self._w.add_metadata(name, values)

    def finish(self) -> RecorderResult:
        if self._open:
            self._open = False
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


def spool_tool() -> Path:
    """The bus listener executable (built with the firmware)."""
    from hil.firmware import BUILD_DIR
    return BUILD_DIR / "can_spool"


class SpoolReader:
    """The records can_spool writes to its file, read as they come (or all at once)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._f = path.open("rb")
        head = self._f.read(SPOOL_HEAD.size)
        if len(head) < SPOOL_HEAD.size:
            self._f.close()
            raise RigError("recorder", f"{path}: not a can_spool file ({len(head)} bytes)")
        magic, self.start_ns = SPOOL_HEAD.unpack(head)
        if magic != SPOOL_MAGIC:
            self._f.close()
            raise RigError("recorder", f"{path}: not a can_spool file (magic {magic!r})")
        self._buf = b""
        self.frames = 0
        self.drops = 0
        self.ended = False
        self.last_ns = 0  # kernel receive time of the last frame read

    def read(self, max_records: int | None = None) -> np.ndarray:
        """The frame records spooled since the last call (the end record is noted)."""
        size = SPOOL_REC.itemsize
        if self.ended:
            return np.zeros(0, SPOOL_REC)
        self._buf += self._f.read(-1 if max_records is None
                                  else max(0, max_records * size - len(self._buf)))
        n = len(self._buf) // size
        if max_records is not None:
            n = min(n, max_records)
        if n == 0:
            return np.zeros(0, SPOOL_REC)
        recs = np.frombuffer(self._buf[:n * size], SPOOL_REC)
        self._buf = self._buf[n * size:]
        end = recs["kind"] == SPOOL_END
        if end.any():
            self.ended = True
            first = int(np.argmax(end))
            last = recs[first]
            recs = recs[:first]
            self.drops = max(self.drops, int(last["drops"]))
            if int(last["can_id"]) != (self.frames + len(recs)) & 0xFFFFFFFF:
                raise RigError("recorder", f"{self.path}: the listener wrote "
                               f"{int(last['can_id'])} frames, the file holds fewer")
        if len(recs):
            self.drops = max(self.drops, int(recs["drops"].max()))
            self.last_ns = int(recs["ts"][-1])
        self.frames += len(recs)
        return recs

    def close(self) -> None:
        self._f.close()


class BusListener:
    """can_spool on the run's bus, started by the harness in a session of its own.

    A terminal's Ctrl-C goes to its whole process group; the listener is not in it, so it
    records the loop's last frames and the harness stops it after them (stop()). A thread
    waits on it, so that a listener that dies during the run is noticed at once (failure()).
    """

    def __init__(self, channel: str, spool: Path, ready_timeout_s: float = 30.0) -> None:
        exe = spool_tool()
        if not exe.exists():
            raise RigError("recorder", f"bus listener not built: {exe} is missing "
                           "(run `make firmware`)")
        self.channel = channel
        self.spool = spool
        self._proc = subprocess.Popen([str(exe), "listen", "--channel", channel,
                                       "--out", str(spool)],
                                      stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE, start_new_session=True)
        self.pid = self._proc.pid
        self.exit_code: int | None = None  # set by the watcher once it has ended
        self.ended_ns: int | None = None  # CLOCK_REALTIME when it was seen to end
        self.err = ""
        self._asked = False  # stop() was called: an end is no failure
        self._watcher: threading.Thread | None = None
        deadline = time.monotonic() + ready_timeout_s
        while True:  # the header is written once the socket is bound
            with contextlib.suppress(FileNotFoundError):
                if spool.stat().st_size >= SPOOL_HEAD.size:
                    break
            if self._proc.poll() is not None or time.monotonic() > deadline:
                self._proc.kill()
                err = (self._proc.communicate()[1] or b"").decode(errors="replace").strip()
                raise RigError("recorder", f"bus listener on {channel} did not start: "
                               f"{err or f'exit code {self._proc.returncode}'}")
            time.sleep(0.005)

    def watch(self) -> None:
        """Start waiting on it (after any fork: a forked thread would be a dead copy)."""
        self._watcher = threading.Thread(target=self._wait, name="forcehil-listener-watch",
                                         daemon=True)
        self._watcher.start()

    def _wait(self) -> None:
        assert self._proc.stderr is not None
        err = self._proc.stderr.read()  # until it exits
        self._proc.wait()
        self.err = err.decode(errors="replace").strip()
        self.ended_ns = time.time_ns()
        self.exit_code = self._proc.returncode

    def how_ended(self) -> str:
        code = self.exit_code
        if code is None:
            return "running"
        if code < 0:
            with contextlib.suppress(ValueError):
                return f"killed by {signal.Signals(-code).name}"
            return f"killed by signal {-code}"
        return f"exit code {code}" + (f": {self.err}" if self.err else "")

    def failure(self) -> str | None:
        """Why it ended before the harness stopped it; None while it listens."""
        if self._asked or self.exit_code is None:
            return None
        return (f"can_spool (pid {self.pid}) on {self.channel} ended during the run "
                f"({self.how_ended()}): the trace has no frames after it")

    def stop(self, timeout_s: float = 60.0) -> dict[str, Any]:
        """Stop it (it spools what its socket still holds, then an end record); how it
        ended, for the recorder."""
        failed = self.failure()
        self._asked = True
        if self._proc.poll() is None:
            self._proc.send_signal(signal.SIGTERM)
        if self._watcher is None:
            self.watch()
        assert self._watcher is not None
        self._watcher.join(timeout_s)
        if self._watcher.is_alive():
            self._proc.kill()
            self._watcher.join()
        return {"pid": self.pid, "exit": self.how_ended(), "failure": failed,
                "ended_ns": self.ended_ns}

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()


class BusTimeline:
    """Frames from the listener placed in virtual time, written with the plant truth in
    tick order.

    A frame belongs to the last tick whose start (TickRecord.wall_ns, CLOCK_REALTIME)
    precedes the kernel's receive time, so frames the faults drop, corrupt or reorder
    still get sane times. Tick j is written once a frame received after tick j+1 started
    has been read: the socket queue is in time order, so tick j has all its frames.
    """

    def __init__(self, rec: RunRecorder, node_id: int) -> None:
        self.rec = rec
        self.plant_ids = {frame_id(m, node_id) for m in ("SENSOR", "COMMAND")}
        self.drive_ids = {frame_id(m, node_id) for m in DRIVE_MESSAGES}
        # the loop counts only what its socket takes in: the window counts the same
        self.loop_rx_ids = {frame_id(m, node_id) for m in LOOP_RX_MESSAGES}
        self.truth = TickRecord()
        self.stamps: list[int] = []
        self.ticks: list[int] = []
        self.rows_done = 0
        self.frames: list[tuple[int, int, bytes]] = []  # (kernel ns, id, data) not written
        self.max_ts = 0
        self.last_idx = 0
        # frames per direction within the loop's window (the loop's own counters' span)
        self.window: list[int | None] = [None, None]
        self.counts = {"plant": 0, "drive": 0, "other": 0}
        self.in_window = {"plant": 0, "drive": 0, "other": 0}

    def add_truth(self, r: TickRecord) -> None:
        for f in dataclasses.fields(TickRecord):
            getattr(self.truth, f.name).extend(getattr(r, f.name))
        self.stamps.extend(r.wall_ns)
        self.ticks.extend(r.tick)
        if len(self.stamps) != len(self.ticks):
            raise RigError("recorder", "the tick loop sent truth rows without wall_ns: "
                           "frames from the bus cannot be placed in time")

    def add_frames(self, recs: np.ndarray) -> None:
        if not len(recs):
            return
        ids = (recs["can_id"] & CAN_ID_MASK).tolist()
        ts = recs["ts"].tolist()
        lens = recs["len"].tolist()
        data = [bytes(d)[:n] for d, n in zip(recs["data"], lens, strict=True)]
        self.frames.extend(zip(ts, ids, data, strict=True))
        self.max_ts = max(self.max_ts, max(ts))

    def _side(self, cid: int) -> str:
        return "plant" if cid in self.plant_ids else "drive" if cid in self.drive_ids \
            else "other"

    def flush(self, final: bool = False) -> None:
        stamps = self.stamps
        if final:
            upto_row, upto_ts = len(stamps), None
        else:
            w = bisect.bisect_right(stamps, self.max_ts) - 1
            if w <= self.rows_done:
                return
            upto_row, upto_ts = w, stamps[w]
        n = len(self.frames)
        if upto_ts is not None:
            n = 0
            while n < len(self.frames) and self.frames[n][0] < upto_ts:
                n += 1
        out: list[Frame] = []
        lo, hi = self.window
        inside = self.in_window
        counts = self.counts
        idx = self.last_idx
        for ts, cid, data in self.frames[:n]:
            idx = max(idx, bisect.bisect_right(stamps, ts, lo=idx) - 1)
            tick = self.ticks[idx] if stamps else 0
            side = self._side(cid)
            counts[side] += 1
            if lo is not None and ts > lo and (hi is None or ts <= hi) and (
                    side != "drive" or cid in self.loop_rx_ids):
                inside[side] += 1
            out.append(Frame(tick, ts, cid, data, TX if side == "plant" else RX))
        self.last_idx = idx
        del self.frames[:n]
        base = self.rows_done
        rows = _rows(self.truth, 0, upto_row - base)
        for f in dataclasses.fields(TickRecord):
            del getattr(self.truth, f.name)[:upto_row - base]
        self.rows_done = upto_row
        self.rec.write_block(out, rows)

    def tick_of(self, ns: int) -> int:
        """The tick that was running at CLOCK_REALTIME ``ns`` (0 before the first)."""
        i = bisect.bisect_right(self.stamps, ns) - 1
        return self.ticks[i] if i >= 0 else 0

    def summary(self, drops: int, frames: int) -> dict[str, Any]:
        lo, hi = self.window
        return {"listener": "can_spool", "frames_recorded": frames, "kernel_drops": drops,
                "frames_plant": self.counts["plant"], "frames_drive": self.counts["drive"],
                "frames_other": self.counts["other"],
                "window_start_ns": lo, "window_end_ns": hi,
                "window_drive_messages": list(LOOP_RX_MESSAGES),
                "window_frames_plant": self.in_window["plant"] if lo is not None else None,
                "window_frames_drive": self.in_window["drive"] if lo is not None else None}


def _rows(r: TickRecord, a: int, b: int) -> TickRecord:
    return TickRecord(**{f.name: getattr(r, f.name)[a:b] for f in dataclasses.fields(TickRecord)})


@dataclass
class RecorderResult:
    counts: dict[str, int]
    frames_by_id: dict[int, int]
    telemetry: dict[int, dict[str, float]]
    status: list[tuple[int, dict[str, float]]]
    counters: dict[str, float]
    bus: dict[str, Any] | None = None  # BusTimeline.summary() when it listened on the bus


def run_signals(period_s: float, record: TickRecord,
                telemetry: dict[int, dict[str, float]]) -> RunSignals:
    """The signals of a run for the specs: plant truth per tick and drive telemetry."""
    sig = RunSignals(period_s)
    ticks = np.asarray(record.tick)
    for name, (source, _, _) in SIGNALS.items():
        if source in ("plant", "host") or name in ("i_ref_a", "drive_state"):
            col = getattr(record, name)
            if len(col) == len(ticks):  # a loop that does not fill it leaves it out
                sig.put(name, ticks, np.asarray(col, dtype=float))
    if len(record.latency_ns) == len(ticks):  # the rig's own timing; < 0 marks a miss
        lat = np.asarray(record.latency_ns, dtype=float) / 1e3
        sig.put("latency_us", ticks, np.where(lat < 0, np.nan, lat))
    # only ticks whose two telemetry frames both arrived, as in the trace's /drive/telemetry
    full = sorted(k for k, row in telemetry.items() if all(f in row for f in TELEMETRY_FIELDS))
    if full:
        for f in TELEMETRY_FIELDS:
            sig.put(f, np.array(full), np.asarray([telemetry[k][f] for k in full], dtype=float))
    return sig


# Recorders never finished when the interpreter exits (a caller that dropped one): the
# writer ignores SIGTERM and may be blocked sending a reply nobody reads, and
# multiprocessing's exit handler would join it forever. A run always finishes its recorder;
# this only ends the strays, before that handler runs (atexit runs handlers last-in first).
_UNFINISHED: weakref.WeakSet[RecorderProcess] = weakref.WeakSet()


def _kill_unfinished() -> None:
    for r in list(_UNFINISHED):
        if r._proc.is_alive():
            r._proc.kill()
            r._proc.join(5)



class RecorderProcess:
    """The recorder in a process of its own, fed blocks of ticks through a pipe.

    In lockstep the plant and the drive take turns on one core; the recorder (JSON and
    MCAP, the slowest part) works on the other. It ignores SIGINT and SIGTERM and
    finishes the file when the harness says so or when the pipe closes because the
    harness died, so a trace is finished whatever happens to the run.

    On a bus (``listen``) the harness starts the listener itself and keeps a journal of
    everything it sends (hil/journal.py) beside the trace: a recorder that dies, at any
    time, costs nothing, since finish() then writes the trace anew from the journal and
    the listener's spool (rebuild()).
    """

    def __init__(self, path: Path, *, listen: str | None = None, **kwargs: Any) -> None:
        """``listen``: a SocketCAN channel to record every frame of from its own socket
        (the frames passed to feed() are then not used); returns once it listens."""
        self.path = path
        self.listener: BusListener | None = None
        self._journal: JournalWriter | None = None
        self._journal_error: OSError | None = None
        self._bus_ended = False
        spool: Path | None = None
        if listen is not None:
            spool = spool_path(path)
            self.listener = BusListener(listen, spool)
            try:
                self._journal = JournalWriter(journal_path(path), kwargs)
            except OSError as e:
                self.listener.close()
                raise RigError("recorder", f"cannot write the run's journal: {e}") from e
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self._conn, path, spool, kwargs),
                                 daemon=False,
                                 name="forcehil-recorder")
        self._proc.start()
        if not _UNFINISHED:  # registered after multiprocessing's own handler: runs before it
            atexit.unregister(_kill_unfinished)
            atexit.register(_kill_unfinished)
        _UNFINISHED.add(self)
        child.close()
        if self.listener is not None:
            self.listener.watch()
        # A writer that lags (MCAP in a loaded VM) must never hold up the tick loop: a
        # blocking pipe write of a block stalled the loop past the drive's SENSOR watchdog.
        # So messages go through an unbounded queue to a thread that does the writes.
        self._outbox: queue.SimpleQueue[tuple[Any, ...] | None] = queue.SimpleQueue()
        self._send_error: BaseException | None = None
        self._sender = threading.Thread(target=self._pump, name="forcehil-recorder-feed",
                                        daemon=True)
        self._sender.start()
        self._frames_done = 0
        self._ticks_done = 0
        self._events_done = 0
        self.listening = listen is not None
        self.result: RecorderResult | None = None
        self.rebuilt: str | None = None  # why the trace was written anew, if it was
        if self.listening:
            try:
                self._reply(60.0)
            except RigError:
                self._proc.join(30)
                if self.listener is not None:
                    self.listener.close()
                raise

    def _pump(self) -> None:
        while (msg := self._outbox.get()) is not None:
            if self._journal is not None and msg[0] != "snapshot":
                try:
                    self._journal.write(msg)
                except OSError as e:  # the run goes on; finish() says so
                    self._journal_error = e
                    self._journal = None
            if self._send_error is not None:
                continue  # the pipe is gone: drop the rest, _send says why
            try:
                self._conn.send(msg)
            except (OSError, EOFError, ValueError) as e:
                self._send_error = e

    def _send(self, msg: tuple[Any, ...]) -> None:
        # with a journal a dead recorder loses nothing: finish() rebuilds from it
        if self._send_error is not None and self._journal is None:
            raise RigError("recorder", f"recorder process {self.why_dead() or 'stopped'}"
                           ) from self._send_error
        self._outbox.put(msg)

    def _flush_outbox(self, timeout_s: float, check: bool = True) -> None:
        """Wait until the sender thread has handed everything queued to the pipe."""
        self._outbox.put(None)
        self._sender.join(timeout_s)
        if self._sender.is_alive():
            self._proc.kill()
            raise RigError("recorder", f"recorder did not take its input within {timeout_s:g} s")
        self._sender = threading.Thread(target=self._pump, name="forcehil-recorder-feed",
                                        daemon=True)
        self._sender.start()
        if check and self._send_error is not None:
            raise RigError("recorder", f"recorder process {self.why_dead() or 'stopped'}"
                           ) from self._send_error

    def why_dead(self) -> str | None:
        if self._proc.is_alive():
            return None
        code = self._proc.exitcode
        if code is not None and code < 0:
            with contextlib.suppress(ValueError):
                return f"was killed by {signal.Signals(-code).name}"
        return f"exited with code {code}"

    def broken(self) -> tuple[str, str, int] | None:
        """A part of the recorder that died during the run: (part, why, CLOCK_REALTIME ns
        when it was seen dead), for the harness to stop the run; None while all is well."""
        if self.listener is not None:
            why = self.listener.failure()
            if why is not None:
                return "bus listener", why, self.listener.ended_ns or time.time_ns()
        if self.result is None and (why := self.why_dead()) is not None:
            lost = "the trace is written anew from the run's journal and bus spool" \
                if self._journal else \
                "the trace is lost from here on"
            return "recorder", f"recorder process {why} during the run ({lost})", time.time_ns()
        return None

    def feed(self, frames: list[Frame], record: TickRecord) -> None:
        """Send what arrived since the last call."""
        n = len(record)
        block = _rows(record, self._ticks_done, n)
        self._send(("block", [] if self.listening else frames[self._frames_done:], block))
        self._frames_done, self._ticks_done = len(frames), n

    def window(self, start_ns: int | None = None, end_ns: int | None = None) -> None:
        """The span (CLOCK_REALTIME) over which the tick loop counted its frames."""
        self._send(("window", start_ns, end_ns))

    def loop_counters(self, counters: dict[str, int]) -> None:
        """The tick loop's own counts (frames, stale ACTUATIONs), kept in the trace."""
        self._send(("loop", counters))

    def _stop_listener(self) -> None:
        if not self._bus_ended:
            self._bus_ended = True
            info = self.listener.stop() if self.listener is not None else None
            self._send(("end_of_bus", info))

    def end_of_bus(self, timeout_s: float = 600.0) -> RecorderResult:
        """The run is over: stop the listener (after the last frame), record what is still
        queued, write it all."""
        self._stop_listener()
        return self._reply(timeout_s)

    def events(self, fired: list[tuple[int, str, str]], period_s: float) -> None:
        """Send the timeline's events that fired since the last call."""
        new = fired[self._events_done:]
        self._events_done = len(fired)
        for tick, kind, label in new:
            self._send(("event", tick * period_s, kind, label))

    def log(self, t_s: float, level: str, message: str, name: str = "hil") -> None:
        self._send(("log", t_s, level, message, name))

    def verdicts(self, t_s: float, rows: list[dict[str, Any]]) -> None:
        self._send(("verdicts", t_s, rows))

    def snapshot(self, timeout_s: float = 600.0) -> RecorderResult:
        """What the recorder has decoded so far (it keeps writing)."""
        self._send(("snapshot",))
        return self._reply(timeout_s)

    def finish(self, timeout_s: float = 600.0) -> RecorderResult:
        """The finished trace; when the recorder died, it is written anew (rebuild())."""
        if self.result is not None:
            return self.result
        self._stop_listener()
        try:
            self._send(("finish",))
            self.result = self._reply(timeout_s)
            self._proc.join(30)
        except RigError as e:
            if self.listener is None:
                raise
            self.result = self._rebuild(str(e))
        self._discard_journal()
        return self.result

    def _rebuild(self, why: str) -> RecorderResult:
        if self._proc.is_alive():  # it failed but lives on: it must not write the file too
            self._proc.kill()
        self._proc.join(30)
        self._flush_outbox(60.0, check=False)  # the journal holds all that was sent
        if self._journal is None:
            raise RigError("recorder", f"{why}; the run's journal could not be written "
                           f"({self._journal_error}): the trace is lost")
        self._journal.close()
        self.rebuilt = (f"the recorder {why}: the trace was written anew from the run's "
                        f"journal and the bus listener's spool")
        return rebuild(self.path, note=self.rebuilt)

    def _discard_journal(self) -> None:
        """The trace holds everything: the journal and the spool are no longer needed."""
        if self._journal is not None:
            self._outbox.put(None)
            self._sender.join(60)
            self._journal.close()
        for p in (journal_path(self.path), spool_path(self.path)):
            if self.listener is not None:
                with contextlib.suppress(OSError):
                    p.unlink()

    def _reply(self, timeout_s: float) -> RecorderResult:
        t0 = time.monotonic()
        self._flush_outbox(timeout_s)
        if not self._conn.poll(max(0.0, timeout_s - (time.monotonic() - t0))):
            self._proc.kill()
            raise RigError("recorder", f"recorder did not finish within {timeout_s:g} s")
        try:
            status, payload = self._conn.recv()
        except EOFError as e:
            raise RigError("recorder", f"recorder process {self.why_dead()}") from e
        if status != "ok":
            raise RigError("recorder", f"recorder failed: {payload}")
        return payload


class _Recording:
    """What the recorder does with the harness's messages: the recorder process and
    rebuild() (a replay of the journal) share it."""

    def __init__(self, rec: RunRecorder, spool: SpoolReader | None, node_id: int,
                 replay: bool = False) -> None:
        self.rec = rec
        self.spool = spool
        self.bt = BusTimeline(rec, node_id) if spool is not None else None
        self.replay = replay  # the spool is complete: read it as far as the truth goes

    @property
    def listening(self) -> bool:
        return self.bt is not None and self.rec.bus is None

    def drain(self) -> None:
        assert self.bt is not None and self.spool is not None
        self.bt.add_frames(self.spool.read())
        self.bt.flush()

    def _read_frames(self) -> None:
        bt, spool = self.bt, self.spool
        assert bt is not None and spool is not None
        if not self.replay:
            bt.add_frames(spool.read())
            return
        last = bt.stamps[-1] if bt.stamps else 0
        while bt.max_ts <= last and len(recs := spool.read(8192)):
            bt.add_frames(recs)

    def handle(self, msg: tuple[Any, ...]) -> RecorderResult | None:
        """One message; returns the result for those that ask for one."""
        kind, rec, bt = msg[0], self.rec, self.bt
        if kind == "block" and bt is not None:
            bt.add_truth(msg[2])
            if self.listening:
                self._read_frames()
            bt.flush()
        elif kind == "block":
            rec.write_block(msg[1], msg[2])
        elif kind == "window" and bt is not None:
            lo, hi = msg[1:]
            bt.window = [lo if lo is not None else bt.window[0],
                         hi if hi is not None else bt.window[1]]
        elif kind == "loop":
            rec.loop = dict(msg[1])
        elif kind == "end_of_bus":
            self.end_of_bus(msg[1])
            return rec.result()
        elif kind == "event":
            rec.event(*msg[1:])
        elif kind == "log":
            rec.log(*msg[1:])
        elif kind == "verdicts":
            rec.verdicts(*msg[1:])
        elif kind == "snapshot":
            return rec.result()
        elif kind == "finish":
            self.end_of_bus(None)
            return rec.finish()
        return None

    def end_of_bus(self, listener: dict[str, Any] | None) -> None:
        """The listener has stopped (``listener``: how, from the harness; None when the
        harness could not say): the rest of its file, the bus figures."""
        rec, bt, spool = self.rec, self.bt, self.spool
        if bt is None or spool is None or rec.bus is not None:
            return
        bt.add_frames(spool.read())
        bt.flush(final=True)
        info = listener or {}
        failure = info.get("failure")
        rec.bus = {**bt.summary(spool.drops, spool.frames),
                   "listener_end_record": spool.ended,
                   "listener_exit": info.get("exit"),
                   "listener_failure": failure,
                   "listener_last_frame_ns": spool.last_ns or None}
        if spool.drops:
            rec.log_last("error", f"the kernel dropped {spool.drops} frame(s) before "
                    "the bus listener read them: the trace misses them")
        if failure or not spool.ended:
            last = bt.tick_of(spool.last_ns) * rec.period_s
            rec.log_last("error", f"{failure or 'the bus listener left no end record'}"
                    f" (its last frame at t = {last:.4f} s)")

    def harness_gone(self) -> None:
        """The pipe closed without a finish: the harness died. Its listener stops with it
        (PR_SET_PDEATHSIG) and writes an end record: wait a little for that."""
        if self.listening and self.spool is not None:
            deadline = time.monotonic() + 5.0
            while not self.spool.ended and time.monotonic() < deadline:
                self.drain()
                time.sleep(0.05)
        with contextlib.suppress(RigError):
            self.end_of_bus(None)
        self.rec.log_last("error", "harness stopped without finishing the run")
        self.rec.finish()


def _serve(conn: Connection, parent_end: Connection, path: Path, spool: Path | None,
           kwargs: dict[str, Any]) -> None:
    parent_end.close()  # else the pipe never reads EOF when the harness dies
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    rec: RunRecorder | None = None
    core: _Recording | None = None
    try:
        rec = RunRecorder(path, **kwargs)
        core = _Recording(rec, None if spool is None else SpoolReader(spool), kwargs["node_id"])
        if spool is not None:
            conn.send(("ok", None))
        # The writer may lag and catch up: the tick loop, the drive and the listener (already
        # started, so it keeps its priority) come first when the CPUs are contended.
        with contextlib.suppress(OSError):
            os.nice(WRITER_NICE)
        while True:
            # drain the spool while the harness is quiet; it never waits on us
            if core.listening and not conn.poll(0.02):
                core.drain()
                continue
            try:
                msg = conn.recv()
            except EOFError:  # the harness died: finish what we have
                core.harness_gone()
                return
            reply = core.handle(msg)
            if msg[0] in ("end_of_bus", "snapshot", "finish"):
                conn.send(("ok", reply))
            if msg[0] == "finish":
                return
    except Exception as e:  # report, then let the file be finished
        with contextlib.suppress(Exception):
            conn.send(("error", f"{type(e).__name__}: {e}"))
        if rec is not None:
            with contextlib.suppress(Exception):
                rec.finish()
        raise
    finally:
        if core is not None and core.spool is not None:
            core.spool.close()


def rebuild(trace: Path, out: Path | None = None, note: str | None = None,
            extra_metadata: dict[str, dict[str, str]] | None = None) -> RecorderResult:
    """Write ``trace`` (or ``out``) anew from the run's journal and the bus listener's
    spool beside it: every frame spooled and every truth row the harness sent. ``note``
    goes to the trace's log."""
    jpath, spath = journal_path(trace), spool_path(trace)
    for p in (jpath, spath):
        if not p.exists():
            raise RigError("recorder", f"cannot rebuild {trace}: {p.name} is missing")
    out = out or trace
    tmp = out.with_name(out.name + ".part")
    msgs = read_journal(jpath)
    first = next(msgs, None)
    if first is None or first[0] != "init":
        raise RigError("recorder", f"cannot rebuild {trace}: {jpath.name} has no start record")
    kw = {k: first[1][k] for k in ("bus", "node_id", "period_s", "metadata", "attachments")}
    rec = RunRecorder(tmp, **kw)
    spool = SpoolReader(spath)
    try:
        for name, meta in (extra_metadata or {}).items():
            rec.add_metadata(name, meta)
        core = _Recording(rec, spool, int(kw["node_id"]), replay=True)
        for msg in msgs:
            if msg[0] not in ("snapshot", "finish"):
                core.handle(msg)
        core.end_of_bus(None)
        if note:
            rec.log_last("warning", note)
        res = rec.finish()
    finally:
        spool.close()
    tmp.replace(out)
    return res
