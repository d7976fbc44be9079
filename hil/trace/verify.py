"""`verify`: is a trace whole, and does it agree with itself and with its run?

Structure and CRCs come from the record-level scan (mcapfile); then the summary's
statistics against what is really in the file, log times per channel, every message
against its channel's JSON Schema, and the frames on the bus against the run's own
counters (summary.json) and against what the drive says it saw (STATUS_COUNTERS). A run
with injected bus faults is not held to the counters: the faults make them differ on
purpose (a babbler on a drive identifier, a corrupted frame the drive counts malformed).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.trace.errors import TraceError
from hil.trace.format import (
    BUS_META_NAME,
    DECODED_INFIX,
    EVENTS_TOPIC,
    JSON_ENCODING,
    LOOP_META_NAME,
    RECOVERY_META_NAME,
    ROS1_ENCODING,
    ROS1_SCHEMA_ENCODING,
    TELEMETRY_TOPIC,
    TRUTH_TOPIC,
    decoded_topic,
)
from hil.trace.mcapfile import McapScan, scan_mcap
from hil.trace.model import Trace
from protocols import frame_id, tick_mask
from protocols.codec import MessageCodec

MAX_PER_KIND = 5  # problems of one kind listed before "... and N more"
COUNTER_MAX = (1 << 20) - 1  # STATUS_COUNTERS fields are 20 bits and saturate
TICK_MASK = tick_mask()
SENSOR_LEN = COMMAND_LEN = 8
# What the plant's socket took in (its filter), when the trace does not say: traces
# written before the loop stopped taking in telemetry
DRIVE_SIDE_MESSAGES = ("ACTUATION", "STATUS", "STATUS_COUNTERS", "TELEMETRY_FORCE",
                       "TELEMETRY_CTRL")


@dataclass
class Report:
    path: Path
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    _kinds: Counter[str] = field(default_factory=Counter)

    def problem(self, kind: str, text: str) -> None:
        self._kinds[kind] += 1
        if self._kinds[kind] <= MAX_PER_KIND:
            self.problems.append(text)

    def close(self) -> None:
        for kind, n in self._kinds.items():
            if n > MAX_PER_KIND:
                self.problems.append(f"... and {n - MAX_PER_KIND} more problems of kind {kind}")

    @property
    def ok(self) -> bool:
        return not self._kinds


def verify(path: Path) -> Report:
    """Check ``path``; raises TraceUnreadableError when it is not an MCAP file at all."""
    scan = scan_mcap(path)
    rep = Report(path)
    for p in scan.problems:
        rep.problem("structure", p)
    trace = Trace(scan)
    if scan.finished:
        _check_summary(scan, rep)
    _check_times(trace, rep)
    _check_schemas(trace, rep)
    try:
        _check_frames(trace, rep)
    except TraceError as e:
        rep.problem("frames", f"frames not compared with the counters: {e.problem}")
    rep.close()
    return rep


def _check_summary(scan: McapScan, rep: Report) -> None:
    st = scan.statistics
    if st is None:
        rep.notes.append("no statistics record in the summary: counts not cross-checked")
        return
    have = Counter(m.channel_id for m in scan.messages)
    for cid in sorted(set(have) | set(st.channel_message_counts)):
        topic = scan.channels[cid].topic if cid in scan.channels else f"channel {cid}"
        n_stat = st.channel_message_counts.get(cid, 0)
        if have[cid] != n_stat:
            rep.problem("statistics", f"{topic}: {have[cid]} messages in the file, "
                        f"the summary statistics say {n_stat}")
    real_chunks = [c for c in scan.chunks if not c.salvaged]
    pairs = [("message_count", st.message_count, len(scan.messages)),
             ("chunk_count", st.chunk_count, len(real_chunks)),
             ("attachment_count", st.attachment_count, len(scan.attachments)),
             ("metadata_count", st.metadata_count, len(scan.metadata)),
             ("schema_count", st.schema_count, len(scan.schemas)),
             ("channel_count", st.channel_count, len(scan.channels))]
    if scan.messages:
        times = [m.log_time for m in scan.messages]
        pairs += [("message_start_time", st.message_start_time, min(times)),
                  ("message_end_time", st.message_end_time, max(times))]
    for name, stated, real in pairs:
        if stated != real:
            rep.problem("statistics", f"summary statistics {name} = {stated}, the file has "
                        f"{real}")
    if scan.chunk_indexes:
        idx = sorted(c.chunk_start_offset for c in scan.chunk_indexes)
        if idx != [c.offset for c in real_chunks]:
            rep.problem("statistics", f"the summary indexes {len(idx)} chunks, the file holds "
                        f"{len(real_chunks)} at other offsets")


def _check_times(trace: Trace, rep: Report) -> None:
    last: dict[int, int] = {}
    # across the whole file too, as a streaming reader (and `mcap doctor
    # --strict-message-order`) reads it: a message before a later-logged one is out of order
    latest, back, first = -1, 0, ""
    for m in trace.scan.messages:
        if m.log_time < latest:
            back += 1
            if not first:
                ch = trace.scan.channels.get(m.channel_id)
                first = (f"{ch.topic if ch else m.channel_id} at {m.log_time} ns after a "
                         f"message at {latest} ns")
        latest = max(latest, m.log_time)
    if back:
        rep.problem("log time order", f"log time order: {back} message(s) logged earlier "
                    f"than one before them in the file, the first: {first}")
    for m in trace.scan.messages:
        prev = last.get(m.channel_id)
        if prev is not None and m.log_time < prev:
            ch = trace.scan.channels.get(m.channel_id)
            topic = ch.topic if ch else f"channel {m.channel_id}"
            rep.problem("log time", f"{topic}: log time goes back from {prev} ns to "
                        f"{m.log_time} ns (sequence {m.sequence})")
        last[m.channel_id] = m.log_time


def _check_ros1(trace: Trace, topic: str, rep: Report) -> None:
    """A fixed-layout ROS 1 channel: its schema is the layout's, every message has it."""
    from hil.trace.ros1 import SCHEMA_TEXTS

    ch = trace.scan.channel_by_topic()[topic]
    s = trace.scan.schemas.get(ch.schema_id)
    want = SCHEMA_TEXTS.get(s.name if s else "")
    if s is None or s.encoding != ROS1_SCHEMA_ENCODING or want is None \
            or s.data.decode(errors="replace") != want:
        rep.problem("schema", f"{topic}: schema {s.name if s else None!r} is not one of "
                    "the trace's fixed ROS 1 layouts")
        return
    try:
        trace.records(topic)
    except TraceError as e:
        rep.problem("message", e.problem)


def _check_schemas(trace: Trace, rep: Report) -> None:
    import jsonschema

    validators: dict[int, Any] = {}
    shape_only: dict[int, bool] = {}
    for cid, ch in trace.scan.channels.items():
        if ch.message_encoding == ROS1_ENCODING:
            _check_ros1(trace, ch.topic, rep)
            continue
        if ch.message_encoding != JSON_ENCODING:
            rep.notes.append(f"{ch.topic}: message encoding {ch.message_encoding!r} "
                             "not checked")
            continue
        s = trace.scan.schemas.get(ch.schema_id)
        if s is None or s.encoding != "jsonschema":
            rep.notes.append(f"{ch.topic}: no JSON Schema, messages only checked to be JSON")
            validators[cid] = None
            continue
        try:
            schema = json.loads(s.data)
            cls = jsonschema.validators.validator_for(schema, jsonschema.Draft202012Validator)
            cls.check_schema(schema)
            validators[cid] = cls(schema)
            shape_only[cid] = _shape_only(schema)
        except (json.JSONDecodeError, jsonschema.SchemaError) as e:
            rep.problem("schema", f"{ch.topic}: schema {s.name!r} is not a valid JSON Schema: "
                        f"{str(e).splitlines()[0]}")
    memo: dict[tuple[int, Any], bool] = {}
    for m in trace.scan.messages:
        if m.channel_id not in validators:
            if m.channel_id not in trace.scan.channels:
                rep.problem("message", f"message on unknown channel {m.channel_id} at log "
                            f"time {m.log_time} ns")
            continue
        topic = trace.scan.channels[m.channel_id].topic
        try:
            doc = json.loads(m.data)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            rep.problem("message", f"{topic}: message {m.sequence} at {m.log_time} ns is not "
                        f"JSON: {e}")
            continue
        v = validators[m.channel_id]
        if v is None:
            continue
        # jsonschema takes ~80 us a message; where the schema constrains only types and
        # keys, every document of one shape gets the same answer, so ask once per shape
        key = (m.channel_id, _shape(doc)) if shape_only[m.channel_id] else None
        if key is not None and memo.get(key) is True:
            continue
        err = jsonschema.exceptions.best_match(v.iter_errors(doc))
        if key is not None:
            memo[key] = err is None
        if err is not None:
            where = "/".join(map(str, err.absolute_path)) or "(top)"
            rep.problem("message", f"{topic}: message {m.sequence} at {m.log_time} ns "
                        f"does not match its schema at {where}: {err.message}")


# JSON Schema keywords under which validity depends only on a document's shape
_SHAPE_KEYWORDS = {"$schema", "$id", "title", "description", "type", "properties", "required",
                   "items", "additionalProperties"}


def _shape_only(schema: Any) -> bool:
    if not isinstance(schema, dict) or not set(schema) <= _SHAPE_KEYWORDS:
        return False
    ap = schema.get("additionalProperties", False)
    props = schema.get("properties", {})
    return (isinstance(ap, bool) and isinstance(props, dict)
            and all(_shape_only(p) for p in props.values())
            and ("items" not in schema or _shape_only(schema["items"])))


def _shape(v: Any) -> Any:
    """Keys, lengths and JSON types (integral floats apart: JSON Schema counts them as
    integers) of a document."""
    if isinstance(v, dict):
        return tuple((k, _shape(x)) for k, x in v.items())
    if isinstance(v, list):
        return ("[", *map(_shape, v))
    if isinstance(v, bool):
        return "b"
    if isinstance(v, int):
        return "i"
    if isinstance(v, float):
        return "F" if v.is_integer() else "f"
    if isinstance(v, str):
        return "s"
    return "n"


def _check_frames(trace: Trace, rep: Report) -> None:
    topics = trace.frame_topics
    if not topics or not trace.run_meta:  # only a forcehil run says who sent which id
        return
    node = trace.node_id
    ids = {n: frame_id(n, node) for n in ("SENSOR", "COMMAND", "ACTUATION", "STATUS",
                                          "STATUS_COUNTERS", "TELEMETRY_FORCE",
                                          "TELEMETRY_CTRL")}
    plant_side = trace.plant_side_ids()
    counters_codec = MessageCodec("STATUS_COUNTERS")
    sensor_codec, command_codec = MessageCodec("SENSOR", node), MessageCodec("COMMAND", node)
    seq_mask = command_codec.signal("seq").mask
    assert command_codec.e2e is not None and command_codec.e2e.max_delta is not None
    seq_delta = command_codec.e2e.max_delta
    last_seq: int | None = None
    bus = _bus_meta(trace, rep)
    drive_side = {frame_id(m, node) for m in (bus or {}).get("window_drive_messages",
                                                             DRIVE_SIDE_MESSAGES)}
    lo, hi = (None, None) if bus is None else (bus.get("window_start_ns"),
                                              bus.get("window_end_ns"))
    tx = rx = n_frames = 0
    win_tx = win_rx = 0
    by_id: Counter[int] = Counter()
    derived = {"late": 0, "missing": 0, "malformed": 0}
    last_tick: int | None = None
    last_report: tuple[dict[str, float], dict[str, int], int] | None = None
    sensor_ticks: set[int] = set()
    sensor_times: list[int] = []  # publish times of the SENSOR frames
    last_drive_ns = -1  # publish time of the drive's last frame
    for topic in topics:
        for r in trace.records(topic):
            d = r.data
            cid, data = int(d.get("id", -1)), bytes(d.get("data", []))
            by_id[cid] += 1
            n_frames += 1
            if cid in plant_side:
                tx += 1
            else:
                rx += 1
                if cid in drive_side:
                    last_drive_ns = max(last_drive_ns, r.publish_time_ns)
            if cid == ids["SENSOR"] and len(data) == SENSOR_LEN:
                sensor_ticks.add(int(sensor_codec.decode(data)["tick"]))
                sensor_times.append(r.publish_time_ns)
            # the loop counts what it sent and what its socket took in between these
            if lo is not None and hi is not None and lo < r.publish_time_ns <= hi:
                if cid in plant_side:
                    win_tx += 1
                elif cid in drive_side:
                    win_rx += 1
            # what the drive should have counted (firmware_c/app: on_sensor, on_command)
            if cid == ids["SENSOR"]:
                if len(data) != SENSOR_LEN or sensor_codec.e2e_problem(data) is not None:
                    _count(derived, "malformed")
                    continue
                tick = int(sensor_codec.decode(data)["tick"])
                if last_tick is not None:
                    diff = (tick - last_tick) & TICK_MASK
                    if diff == 0 or diff >= (TICK_MASK + 1) >> 1:
                        _count(derived, "late")
                        continue
                    _count(derived, "missing", diff - 1)
                last_tick = tick
            elif cid == ids["COMMAND"]:
                cmd = command_codec.decode(data) if len(data) == COMMAND_LEN else None
                if cmd is None or command_codec.e2e_problem(data) is not None or \
                        int(cmd["mode"]) not in (0, 1):
                    _count(derived, "malformed")
                    continue
                # the seq rule (DBC COMMAND.seq); the drive also takes any command while in
                # FAULT, which a run without injected faults, where this is compared, has not
                seq = int(cmd["seq"])
                if int(cmd["mode"]) == 1 and last_seq is not None and \
                        not 0 < (seq - last_seq) & seq_mask <= seq_delta:
                    _count(derived, "late")
                    continue
                last_seq = seq
            elif cid == ids["STATUS_COUNTERS"] and len(data) == counters_codec.length:
                last_report = (counters_codec.decode(data), dict(derived),
                               r.log_time_ns - trace.origin_ns)
    rep.notes.append(f"frames: {tx} from the plant/host side, {rx} from the drive")
    if trace.recovered:
        _note_recovery(trace, bus, rep)
    if bus is not None:
        rep.notes.append(f"bus listener: {bus.get('frames_recorded')} frames recorded, "
                         f"{bus.get('kernel_drops')} dropped by the kernel")
        drops = bus.get("kernel_drops")
        if drops:
            rep.problem("bus", f"the kernel dropped {drops} frame(s) before the recorder's "
                        "listener read them: the trace misses them")
        if bus.get("frames_recorded") != n_frames:
            rep.problem("bus", f"the listener recorded {bus.get('frames_recorded')} frames, "
                        f"the trace holds {n_frames}")
        if bus.get("listener_failure"):
            rep.problem("bus", f"the bus listener {bus['listener_failure']}")
        elif bus.get("listener_end_record") is False:
            rep.problem("bus", "the bus listener left no end record "
                        f"({bus.get('listener_exit') or 'it did not stop cleanly'}): frames "
                        "after its last one may be missing")

    faults = _fault_events(trace)
    if faults:
        rep.notes.append(f"injected bus faults ({', '.join(sorted(faults))}): frames not "
                         "compared with the loop's or the drive's counters, which the "
                         "faults make differ on purpose")
        last_report = None
    else:
        _check_sensor_per_tick(trace, sensor_ticks, rep)
    loop = trace.metadata.get(LOOP_META_NAME, {})
    if lo is not None and hi is None and not faults:
        rep.notes.append("the loop's counting window was never closed (a run recorded "
                         "before early ends closed it): frames not compared with the loop's "
                         "counters")
    if lo is not None and hi is not None and not faults:
        rep.notes.append(f"frames while the loop counted: {win_tx} from the plant/host "
                         f"side, {win_rx} from the drive")
    if loop and lo is not None and hi is not None and not faults:
        for key, have in (("frames_tx", win_tx), ("frames_rx", win_rx)):
            if key in loop and int(loop[key]) != have:
                side = "plant/host side" if key == "frames_tx" else "drive"
                rep.problem("counters", f"the loop counted {key} = {loop[key]} (metadata "
                            f"forcehil.loop), the trace holds {have} frames from the {side} "
                            "while it counted")
    summary = trace.path.parent / "summary.json"
    if summary.exists() and not faults:
        if lo is not None and hi is not None:
            _check_summary_json(summary, trace, win_tx, win_rx, rep, in_window=True)
        elif lo is None:
            _check_summary_json(summary, trace, tx, rx, rep)
    if bus is not None and not faults and last_report is not None:
        # the drive answers every SENSOR it accepts with one ACTUATION; those after its
        # last frame found it gone (a run cut short by a dead drive)
        said = last_report[0]
        unanswered = sum(1 for t in sensor_times if t > last_drive_ns)
        if unanswered:
            rep.notes.append(f"{unanswered} SENSOR frame(s) after the drive's last frame in "
                             "the trace: their answers are not in it (the drive or the "
                             "recording stopped)")
        accepted = by_id[ids["SENSOR"]] - unanswered - int(said.get("late", 0)) \
            - int(said.get("malformed", 0))
        if by_id[ids["ACTUATION"]] != accepted and int(said.get("malformed", 0)) == 0:
            rep.problem("counters", f"{by_id[ids['ACTUATION']]} ACTUATION frames for "
                        f"{accepted} SENSOR frames the drive accepted (its STATUS_COUNTERS: "
                        f"late {int(said.get('late', 0))})")

    if last_report is not None:
        said, want, t_ns = last_report
        for k, n in want.items():
            if int(said.get(k, -1)) != n:
                rep.problem("counters", f"the drive's last STATUS_COUNTERS (at {t_ns / 1e9:g} s) "
                            f"says {k} = {int(said.get(k, -1))}, the SENSOR/COMMAND frames in "
                            f"the trace up to then give {n}")

    # decoded topics hold one message per well-formed frame of their kind
    bus = trace.run_meta.get("channel")
    for name in ("COMMAND", "STATUS", "STATUS_COUNTERS"):
        topic = next((t for t in trace.topics if t.endswith(DECODED_INFIX + name)
                      and (bus is None or t == decoded_topic(bus, name))), None)
        if topic is None:
            continue
        n_frames = by_id[ids[name]]
        if trace.count(topic) > n_frames:
            rep.problem("decoded", f"{topic}: {trace.count(topic)} messages for "
                        f"{n_frames} {name} frames")
    tel = next((t for t in trace.topics if t == TELEMETRY_TOPIC), None)
    if tel is not None:
        most = min(by_id[ids["TELEMETRY_FORCE"]], by_id[ids["TELEMETRY_CTRL"]])
        if trace.count(tel) > most:
            rep.problem("decoded", f"{tel}: {trace.count(tel)} messages, more than the "
                        f"{most} complete pairs of TELEMETRY frames")


def _check_sensor_per_tick(trace: Trace, sensor_ticks: set[int], rep: Report) -> None:
    """The plant sends one SENSOR a tick: /plant/truth ticks after the last SENSOR frame
    are ticks whose frames the trace lacks (a listener that died, a recording cut short).
    Gaps inside the record are the drive's counters' to explain (checked below)."""
    if TRUTH_TOPIC not in trace.topics:
        return
    ticks = [int(r.data["tick"]) for r in trace.records(TRUTH_TOPIC)
             if isinstance(r.data.get("tick"), int)]
    missing: list[int] = []
    for k in reversed(ticks):
        if k & TICK_MASK in sensor_ticks:
            break
        missing.append(k)
    if missing:
        first, last = missing[-1], missing[0]
        rep.problem("frames", f"the frames end before {TRUTH_TOPIC}: its last {len(missing)} "
                    f"ticks ({first}-{last}, t = {first * trace.period_s:.4f} to "
                    f"{last * trace.period_s:.4f} s) have no SENSOR frame in the trace: it "
                    "lacks their frames")


def _note_recovery(trace: Trace, bus: dict[str, Any] | None, rep: Report) -> None:
    """What a recovered trace is and what it cannot be checked against."""
    meta = trace.metadata.get(RECOVERY_META_NAME, {})
    if meta.get("rebuilt_from"):
        rep.notes.append(f"recovered: rebuilt from {meta['rebuilt_from']} (the run's journal "
                         "and bus spool)")
    else:
        rep.notes.append(f"recovered: copied from {meta.get('complete_bytes', '?')} complete "
                         f"of {meta.get('source_bytes', '?')} bytes of "
                         f"{meta.get('source', '?')}")
    lacks = [name for name, have in ((BUS_META_NAME, bus is not None),
                                     (LOOP_META_NAME, LOOP_META_NAME in trace.metadata))
             if not have]
    if lacks:
        rep.notes.append(f"recovered without {' and '.join(lacks)} (written when a trace is "
                         "finished): frames not compared with the listener's count, its "
                         "kernel drops or the loop's counters")


def _count(c: dict[str, int], key: str, n: int = 1) -> None:
    c[key] = min(COUNTER_MAX, c[key] + n)


def _bus_meta(trace: Trace, rep: Report) -> dict[str, Any] | None:
    raw = trace.metadata.get(BUS_META_NAME)
    if raw is None:
        return None
    try:
        return {k: json.loads(v) for k, v in raw.items()}
    except json.JSONDecodeError as e:
        rep.problem("bus", f"metadata {BUS_META_NAME} is not JSON: {e}")
        return None


def _fault_events(trace: Trace) -> set[str]:
    from hil.scenario import FAULT_KEYS
    if EVENTS_TOPIC not in trace.topics:
        return set()
    return {str(r.data.get("kind")) for r in trace.records(EVENTS_TOPIC)
            if r.data.get("kind") in FAULT_KEYS}


def _check_summary_json(path: Path, trace: Trace, tx: int, rx: int, rep: Report,
                        in_window: bool = False) -> None:
    try:
        summ = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        rep.problem("summary.json", f"{path}: cannot read: {e}")
        return
    named = summ.get("trace")
    source = trace.metadata.get(RECOVERY_META_NAME, {}).get("source")
    if named and Path(named).name not in (trace.path.name, source):
        rep.notes.append(f"{path} describes {Path(named).name}, not this file: not compared")
        return
    ticks = (summ.get("metrics") or {}).get("ticks")
    if trace.recovered and isinstance(ticks, int):
        have = trace.count(TRUTH_TOPIC)
        if have < ticks:
            rep.problem("recovered", f"the run made {ticks} ticks ({path}), the recovered "
                        f"trace holds {have}: the last {ticks - have} ticks and their frames "
                        "are missing")
            return
    metrics = summ.get("metrics") or {}
    for key, have in (("frames_tx", tx), ("frames_rx", rx)):
        want = metrics.get(key)
        if want is None:
            continue
        if want != have:
            side = "plant/host side" if key == "frames_tx" else "drive"
            span = " while the loop counted" if in_window else ""
            rep.problem("summary.json", f"{path}: metrics.{key} = {want}, the trace holds "
                        f"{have} frames from the {side}{span}")
