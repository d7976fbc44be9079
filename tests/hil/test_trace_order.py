"""Traces in log-time order across the whole file, read as a streaming reader reads them
(the mcap package's StreamReader, in file order): what `mcap doctor
--strict-message-order` checks."""

from __future__ import annotations

from pathlib import Path

from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from hil.recorder import RunRecorder
from hil.scenario import load_scenario
from hil.sil import run_sil
from hil.trace.verify import verify
from plant_emulator.lockstep import RX, Frame, TickRecord
from protocols import frame_id
from protocols.codec import MessageCodec

ROOT = Path(__file__).resolve().parents[2]


def _in_file_order(path: Path) -> list[tuple[str, int]]:
    topics: dict[int, str] = {}
    out = []
    with path.open("rb") as f:
        for r in StreamReader(f, skip_magic=False).records:
            if isinstance(r, Channel):
                topics[r.id] = r.topic
            elif isinstance(r, Message):
                out.append((topics[r.channel_id], r.log_time))
    return out


def _backwards(msgs: list[tuple[str, int]]) -> list[tuple[int, str, int, int]]:
    latest, bad = -1, []
    for i, (topic, t) in enumerate(msgs):
        if t < latest:
            bad.append((i, topic, t, latest))
        latest = max(latest, t)
    return bad


def test_a_sil_trace_is_in_order_with_the_truth_among_the_frames(tmp_path: Path) -> None:
    scn = load_scenario(ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml")
    run_sil(scn, tmp_path)
    msgs = _in_file_order(tmp_path / "trace.mcap")
    assert _backwards(msgs) == []
    topics = [t for t, _ in msgs]
    # the plant truth is written with the frames of its tick, not after all of them
    assert topics.index("/plant/truth") < len(topics) // 100
    assert "/scenario/events" in topics[:len(topics) // 2]
    assert verify(tmp_path / "trace.mcap").ok


def test_late_telemetry_events_and_logs_do_not_go_back_in_time(tmp_path: Path) -> None:
    path = tmp_path / "t.mcap"
    rec = RunRecorder(path, bus="vcan0", node_id=1, period_s=1e-4, metadata={},
                      attachments={})
    tel = MessageCodec("TELEMETRY_FORCE")
    rec.log(0.0, "info", "start")
    rec.log(0.05, "warning", "written at the end, for the middle of the run")
    r = TickRecord()
    frames = []
    for k in range(1000):
        r.append_at_rest(k, k)
        if k % 10 == 3:  # telemetry arriving 3 ticks after the tick it speaks of
            frames.append(Frame(k, k, frame_id("TELEMETRY_FORCE", 1),
                                tel.encode({"tick_lo": k - 3, "force_hat_n": 1.0,
                                            "dist_hat_n": 0.0}), RX))
    rec.event(0.02, "force", "step")  # fired inside the block, sent after it
    rec.write_block(frames, r)
    rec.verdicts(0.1, [])
    rec.finish()
    assert _backwards(_in_file_order(path)) == []
    assert [p for p in verify(path).problems if "log time" in p] == []


def test_the_check_sees_a_trace_out_of_order(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "bad.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        a = w.register_channel("/a", "json", sid)
        b = w.register_channel("/b", "json", sid)
        w.add_message(a, log_time=200, data=b"{}", publish_time=200)
        w.add_message(b, log_time=100, data=b"{}", publish_time=100)
        w.finish()
    assert _backwards(_in_file_order(path)) == [(1, "/b", 100, 200)]
    rep = verify(path)
    assert any(p.startswith("log time order: 1 message") for p in rep.problems), rep.problems
