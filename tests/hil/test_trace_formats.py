"""The trace's encodings: the per-tick topics as fixed-layout ROS 1 messages that mcap's own
ROS 1 decoder reads field for field as hil's decoder does, log times on the run's wall-clock
origin, and traces of the previous writer (JSON throughout, log time from 0) still read."""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros1.decoder import DecoderFactory

from hil.cli import main
from hil.recorder import RunRecorder
from hil.recorder.writer import rows_of
from hil.trace.format import (
    META_NAME,
    ROS1_ENCODING,
    TELEMETRY_FIELDS,
    TELEMETRY_TOPIC,
    TIME_ORIGIN_KEY,
    TRUTH_TOPIC,
)
from hil.trace.model import open_trace
from hil.trace.rejudge import check
from hil.trace.verify import verify
from plant_emulator.lockstep import RX, Frame, TickRecord
from protocols import frame_id
from protocols.codec import MessageCodec
from tests.hil.trace_read import messages
from tests.hil.trace_synth import make_run

JSON_RUN = Path(__file__).parent / "data" / "json_run"  # written by the all-JSON writer


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_run(tmp_path_factory.mktemp("run"))


def _ros_fields(msg: object, names: list[str]) -> dict[str, object]:
    return {n: getattr(msg, n) for n in names}


def test_mcaps_ros1_decoder_reads_what_hil_decodes(run: Path) -> None:
    trace = open_trace(run)
    frames_topic = trace.frame_topics[0]
    ros1 = [c.topic for c in trace.scan.channels.values() if c.message_encoding == ROS1_ENCODING]
    with run.open("rb") as f:
        got: dict[str, list[object]] = {}
        for _s, ch, _m, dec in make_reader(f, decoder_factories=[DecoderFactory()]
                                            ).iter_decoded_messages(topics=ros1):
            got.setdefault(ch.topic, []).append(dec)
    assert set(got) == {frames_topic, TRUTH_TOPIC, TELEMETRY_TOPIC}
    for topic in (TRUTH_TOPIC, TELEMETRY_TOPIC):
        ours = [r.data for r in trace.records(topic)]
        assert len(ours) == len(got[topic]) > 0
        for a, b in zip(ours, got[topic], strict=True):
            assert _ros_fields(b, list(a)) == a
    frames = [r.data for r in trace.records(frames_topic)]
    for a, b in zip(frames, got[frames_topic], strict=True):
        assert (b.id, b.dlc, list(b.data)[:b.dlc]) == (a["id"], a["dlc"], a["data"])
        assert (b.header.stamp.secs, b.header.stamp.nsecs) == (a["header"]["stamp"]["sec"],
                                                               a["header"]["stamp"]["nsec"])
        assert b.header.frame_id == a["header"]["frame_id"] and not b.is_error


def test_log_time_is_the_wall_clock_origin_plus_virtual_time(run: Path) -> None:
    trace = open_trace(run)
    origin = int(trace.metadata[META_NAME][TIME_ORIGIN_KEY])
    assert origin > 1_600_000_000 * 10**9  # ns since the Unix epoch, not since 1970 + 0 s
    truth = trace.records(TRUTH_TOPIC)
    period = trace.period_s
    for r in truth:
        assert r.log_time_ns == origin + round(r.data["tick"] * period * 1e9)
        assert r.log_time_s == pytest.approx(r.data["t_s"], abs=1e-9)
    frames = trace.records(trace.frame_topics[0])
    assert all(r.data["header"]["stamp"]["sec"] * 10**9 + r.data["header"]["stamp"]["nsec"]
               == r.log_time_ns for r in frames)
    assert verify(run).ok


def test_a_json_trace_of_the_previous_writer_still_reads(tmp_path: Path) -> None:
    folder = tmp_path / "json_run"
    shutil.copytree(JSON_RUN, folder)
    trace = open_trace(folder / "trace.mcap")
    assert trace.origin_ns == 0
    assert {trace.scan.channels[c].message_encoding for c in trace.scan.channels} == {"json"}
    truth = trace.records(TRUTH_TOPIC)
    assert [r.data["tick"] for r in truth] == list(range(len(truth))) and len(truth) > 100
    assert truth[5].log_time_s == pytest.approx(truth[5].data["t_s"])
    assert verify(folder / "trace.mcap").ok
    res = check(trace)  # the specs judged anew from the trace give the stored verdicts
    assert res.differences == [] and res.measurements
    for cmd in (["info"], ["export", "--topic", TRUTH_TOPIC, "--csv", "--out",
                           str(tmp_path / "t.csv")]):
        assert main(["trace", cmd[0], str(folder / "trace.mcap"), *cmd[1:]]) == 0


def _rows_one_by_one(frames: list[Frame]) -> tuple[dict[int, dict[str, float]],
                                                   list[tuple[int, dict[str, float]]]]:
    """The telemetry rows as the recorder assembled them frame by frame before (reference)."""
    codecs = {frame_id(m, 1): MessageCodec(m) for m in ("TELEMETRY_FORCE", "TELEMETRY_CTRL")}
    rows: dict[int, dict[str, float]] = {}
    written = []
    for fr in frames:
        c = codecs.get(fr.can_id)
        if c is None:
            continue
        vals = c.decode(fr.data)
        full = fr.tick - ((fr.tick - int(vals.pop("tick_lo"))) & 0xFFFF)
        row = rows.setdefault(full, {})
        row.update(vals)
        if all(f in row for f in TELEMETRY_FIELDS):
            written.append((full, {f: row[f] for f in TELEMETRY_FIELDS}))
    return rows, written


# one block without repeats: the vectorized rows; repeats or short blocks: row by row;
# every frame there and on time: each tick's two frames paired in order
@pytest.mark.parametrize(("block", "repeats", "faults"),
                         [(5000, False, True), (5000, True, True), (37, False, True),
                          (5000, False, False), (37, False, False)])
def test_telemetry_rows_as_frame_by_frame_with_repeats_losses_and_lateness(
        tmp_path: Path, block: int, repeats: bool, faults: bool) -> None:
    rng = random.Random(block)
    tf, tc = MessageCodec("TELEMETRY_FORCE"), MessageCodec("TELEMETRY_CTRL")
    frames: list[Frame] = []
    r = TickRecord()
    for k in range(5000):
        r.append_at_rest(k, k)
        for codec, sig in ((tf, "force_hat_n"), (tc, "acc_ref_m_per_s2")):
            u = rng.random()
            if u < 0.02 and faults:
                continue  # lost
            late = rng.choice((0, 0, 0, 1, 3)) if faults else 0
            data = codec.encode({"tick_lo": k & 0xFFFF, sig: rng.uniform(-5, 5)})
            frames.append(Frame(k + late, k, codec.can_id, data, RX))
            if repeats and u > 0.98:  # repeated, with other values
                frames.append(Frame(k + late, k, codec.can_id, codec.encode(
                    {"tick_lo": k & 0xFFFF, sig: rng.uniform(-5, 5)}), RX))
    frames.sort(key=lambda f: f.tick)
    rows, written = _rows_one_by_one(frames)
    rec = RunRecorder(tmp_path / "t.mcap", bus="vcan0", node_id=1, period_s=1e-4,
                      metadata={"period_s": "0.0001"}, attachments={})
    for a in range(0, 5000 + 4, block):
        rec.write_block([f for f in frames if a <= f.tick < a + block],
                        rows_of(r, a, a + block) if a < 5000 else TickRecord())
    res = rec.finish()
    assert dict(res.telemetry) == rows
    got = [(m["tick"], {f: m[f] for f in TELEMETRY_FIELDS})
           for m in messages(tmp_path / "t.mcap", TELEMETRY_TOPIC)]
    assert got == written and len(written) > 4000
