"""The recorder process: a finished, indexed trace whatever happens to the harness."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from hil.recorder import RecorderProcess
from hil.signals import run_signals
from plant_emulator.lockstep import RX, TX, Frame, TickRecord
from protocols import frame_id
from protocols.codec import MessageCodec
from tests.hil.trace_read import messages, topic_counts

KW = {"bus": "vcan0", "node_id": 1, "period_s": 1e-4,
      "metadata": {"scenario": "synthetic"}, "attachments": {"s.toml": b"[scenario]\n"}}


def _fill(frames: list[Frame], rec: TickRecord, k0: int, k1: int) -> None:
    sensor, act = MessageCodec("SENSOR"), MessageCodec("ACTUATION")
    tel = MessageCodec("TELEMETRY_FORCE")
    ctl = MessageCodec("TELEMETRY_CTRL")
    for k in range(k0, k1):
        frames.append(Frame(k, 0, frame_id("SENSOR", 1),
                            sensor.encode({"tick": k, "pos_m": k * 1e-9}), TX))
        frames.append(Frame(k, 0, frame_id("ACTUATION", 1),
                            act.encode({"tick": k, "i_ref_a": 0.01, "state": 2}), RX))
        frames.append(Frame(k, 0, frame_id("TELEMETRY_FORCE", 1),
                            tel.encode({"tick_lo": k & 0xFFFF, "force_hat_n": 0.05,
                                        "dist_hat_n": 0.1}), RX))
        frames.append(Frame(k, 0, frame_id("TELEMETRY_CTRL", 1),
                            ctl.encode({"tick_lo": k & 0xFFFF, "acc_ref_m_per_s2": 1.0,
                                        "exec_time_us": 2.0}), RX))
        for col, v in (("tick", k), ("pos_m", k * 1e-9), ("enc_pos_m", k * 1e-9),
                       ("vel_m_per_s", 0.0), ("current_a", 0.01), ("i_ref_a", 0.01),
                       ("force_true_n", 0.1), ("force_cmd_n", 0.1), ("mass_kg", 1.0),
                       ("in_contact", True), ("latency_ns", 1000)):
            getattr(rec, col).append(v)


def test_blocks_events_verdicts_and_signals(tmp_path: Path) -> None:
    path = tmp_path / "t.mcap"
    rp = RecorderProcess(path, **KW)
    frames: list[Frame] = []
    rec = TickRecord()
    rp.events([(0, "force", "force force_cmd_n=0.1")], 1e-4)
    for b in range(3):
        _fill(frames, rec, b * 100, (b + 1) * 100)
        rp.feed(frames, rec)
    snap = rp.snapshot()
    sig = run_signals(1e-4, rec, snap.telemetry)
    assert len(sig.get("force_hat_n").values) == 300  # type: ignore[union-attr]
    rp.verdicts(0.03, [{"name": "x", "kind": "stable", "signal": "force_true_n", "value": None,
                        "unit": "%", "limit": "", "outcome": "UNSET", "detail": ""}])
    res = rp.finish()
    counts = topic_counts(path)
    assert counts["/can/vcan0/frames"] == 1200 == res.counts["/can/vcan0/frames"]
    assert counts["/plant/truth"] == 300 and counts["/drive/telemetry"] == 300
    assert counts["/scenario/events"] == 1 and counts["/hil/verdicts"] == 1
    truth = messages(path, "/plant/truth")
    assert [m["tick"] for m in truth] == list(range(300))
    assert truth[5]["in_contact"] is True


def test_trace_is_finished_when_the_harness_is_killed(tmp_path: Path) -> None:
    path = tmp_path / "t.mcap"
    script = textwrap.dedent(f"""
        import os, sys, time
        sys.path.insert(0, {str(Path(__file__).resolve().parents[2])!r})
        from pathlib import Path
        from hil.recorder import RecorderProcess
        from plant_emulator.lockstep import TickRecord
        from tests.hil.test_recorder import KW, _fill
        rp = RecorderProcess(Path({str(path)!r}), **KW)
        frames, rec = [], TickRecord()
        _fill(frames, rec, 0, 500)
        rp.feed(frames, rec)
        rp.snapshot()  # the block has been written
        print("ready", flush=True)
        time.sleep(60)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline().strip() == "ready"
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    # the recorder sees its pipe close and finishes the file on its own
    for _ in range(200):
        try:
            counts = topic_counts(path)
            break
        except Exception:
            import time
            time.sleep(0.05)
    else:
        raise AssertionError("trace was not finished")
    assert counts["/plant/truth"] == 500
    logs = messages(path, "/hil/log")
    assert any("harness stopped" in m["message"] for m in logs)


def test_feed_never_waits_for_a_stalled_recorder(tmp_path: Path) -> None:
    # The tick loop must not stall behind a writer that lags (a stalled loop trips the
    # drive's SENSOR watchdog): with the recorder stopped, blocks far beyond a pipe's
    # buffer are still taken at once, and all of them are written once it runs again.
    import threading
    path = tmp_path / "t.mcap"
    rp = RecorderProcess(path, **KW)
    frames: list[Frame] = []
    rec = TickRecord()

    def loop() -> None:
        for b in range(20):
            _fill(frames, rec, b * 500, (b + 1) * 500)
            rp.feed(frames, rec)

    os.kill(rp._proc.pid, signal.SIGSTOP)
    try:
        t = threading.Thread(target=loop)
        t.start()
        t.join(120)
        assert not t.is_alive(), "feed() blocked on a stalled recorder"
    finally:
        os.kill(rp._proc.pid, signal.SIGCONT)
    rp.finish()
    assert [m["tick"] for m in messages(path, "/plant/truth")] == list(range(10000))


def test_messages_are_written_in_tick_order_across_topics(tmp_path: Path) -> None:
    # so that a prefix cut by a crash holds every topic up to its time, not frames only
    from mcap.reader import make_reader

    path = tmp_path / "t.mcap"
    rp = RecorderProcess(path, **KW)
    frames: list[Frame] = []
    rec = TickRecord()
    _fill(frames, rec, 0, 400)
    rp.feed(frames, rec)
    rp.finish()
    with path.open("rb") as f:
        times = [(m.log_time, c.topic) for _s, c, m in
                 make_reader(f).iter_messages(log_time_order=False)
                 if c.topic in ("/can/vcan0/frames", "/plant/truth")]
    assert [t for t, _ in times] == sorted(t for t, _ in times)
    assert {c for _, c in times[:10]} == {"/can/vcan0/frames", "/plant/truth"}


def test_bus_frames_go_in_the_tick_running_when_they_arrived(tmp_path: Path) -> None:
    """BusTimeline on made-up listener records (the listener itself: test_bus_listener)."""
    import numpy as np

    from hil.recorder import SPOOL_REC, BusTimeline, RunRecorder
    from hil.trace.model import open_trace

    path = tmp_path / "t.mcap"
    rr = RunRecorder(path, **KW)
    bt = BusTimeline(rr, 1)
    bt.window = [50, 10**9]
    rec = TickRecord()
    for k in range(10):
        rec.append_at_rest(k, 100 + k * 100)  # tick k starts at 100 + 100 k ns
    bt.add_truth(rec)
    recs = np.zeros(25, SPOOL_REC)
    recs["ts"] = np.arange(25) * 40 + 10  # the last one at 970 ns, inside tick 8
    recs["can_id"] = frame_id("SENSOR", 1)
    recs["len"] = 8
    bt.add_frames(recs)
    bt.flush()
    # ticks 0..7 are complete (a frame after tick 8 began has been read); tick 8 may grow
    assert bt.rows_done == 8 and len(bt.frames) == 2
    bt.flush(final=True)
    rr.finish()
    assert bt.counts["plant"] == 25 and bt.in_window["plant"] == 23  # 10, 50 ns: not after 50
    t = open_trace(path)
    got = [(r.log_time_ns - t.origin_ns, r.publish_time_ns)
           for r in t.records("/can/vcan0/frames")]
    want = [(round(max(0, (ts - 100) // 100) * 1e-4 * 1e9), ts) for ts in recs["ts"].tolist()]
    assert got == want
    assert t.count("/plant/truth") == 10


def test_bus_frames_keep_their_flags_and_error_frames_become_events(tmp_path: Path) -> None:
    """Extended, remote and error frames from the listener keep what they are; an error
    frame's controller state (here: error passive, then bus-off) is an event."""
    import numpy as np

    from hil.recorder import SPOOL_REC, BusTimeline, RunRecorder
    from hil.trace.model import open_trace
    from protocols.errframes import EFF_FLAG, ERR_FLAG, RTR_FLAG

    path = tmp_path / "t.mcap"
    rr = RunRecorder(path, **KW)
    bt = BusTimeline(rr, 1)
    rec = TickRecord()
    for k in range(4):
        rec.append_at_rest(k, 100 + k * 100)
    bt.add_truth(rec)
    recs = np.zeros(4, SPOOL_REC)
    recs["ts"] = [150, 250, 350, 360]
    recs["can_id"] = [EFF_FLAG | 0x1ABCDE, RTR_FLAG | 0x123, ERR_FLAG | 0x004,
                      ERR_FLAG | 0x040]
    recs["len"] = [2, 0, 8, 8]
    data = np.zeros((4, 8), np.uint8)
    data[0, :2] = [1, 2]
    data[2, 1] = 0x20  # TX error passive
    recs["data"] = [bytes(row) for row in data]
    bt.add_frames(recs)
    bt.flush(final=True)
    rr.finish()
    t = open_trace(path)
    frames = [r.data for r in t.records("/can/vcan0/frames")]
    assert [(f["id"], f["is_extended"], f["is_rtr"], f["is_error"]) for f in frames] == [
        (0x1ABCDE, True, False, False), (0x123, False, True, False),
        (0x004, False, False, True), (0x040, False, False, True)]
    assert frames[0]["data"] == [1, 2] and bt.counts["other"] == 4
    events = [(r.data["kind"], r.data["label"]) for r in t.records("/scenario/events")]
    assert events == [("can_error", "controller, TX error passive"), ("can_error", "bus-off")]
