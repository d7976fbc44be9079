"""--live (hil/live.py): a Foxglove WebSocket client receives the run's topics as they are
written, and the trace is the same with a viewer as without."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest
from mcap.reader import make_reader

from hil.errors import ScenarioError
from hil.live import LiveServer, parse_address
from hil.scenario import load_scenario
from hil.sil import run_sil
from hil.trace.format import (
    TELEMETRY_TOPIC,
    TRUTH_TOPIC,
    frames_topic,
)
from hil.trace.model import open_trace
from protocols import frame_id
from tests.hil.foxglove_client import Viewer
from tests.hil.trace_read import messages

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"


def _messages(trace: Path) -> dict[str, list[tuple[int, int, bytes]]]:
    """topic -> [(log time, publish time, payload)] in file order."""
    out: dict[str, list[tuple[int, int, bytes]]] = defaultdict(list)
    with trace.open("rb") as f:
        for _s, ch, m in make_reader(f).iter_messages(log_time_order=False):
            out[ch.topic].append((m.log_time, m.publish_time, m.data))
    return out


def test_parse_address() -> None:
    assert parse_address("8765") == ("127.0.0.1", 8765)
    assert parse_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    for bad in ("x", "1:2:x", "70000", "host:"):
        with pytest.raises(ScenarioError, match="--live"):
            parse_address(bad)


def test_port_taken_is_a_clear_error() -> None:
    from hil.errors import EnvironmentProblemError
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(EnvironmentProblemError, match="Foxglove server cannot start"):
            LiveServer("127.0.0.1", s.getsockname()[1])


def test_sil_trace_same_with_a_viewer(tmp_path: Path) -> None:
    scn = load_scenario(SCENARIO)
    server = LiveServer("127.0.0.1", 0)
    viewer = Viewer(f"ws://127.0.0.1:{server.port}")
    try:
        run_sil(scn, tmp_path / "first", live=server)  # advertises the channels
        viewer.start()
        assert viewer.subscribed.wait(30), viewer.error
        # the server takes the subscription on its own loop, and a SIL run can be over
        # before: wait until the taps see it
        deadline = time.monotonic() + 30
        while not server.watched and time.monotonic() < deadline:
            time.sleep(0.01)
        assert server.watched
        run_sil(scn, tmp_path / "watched", live=server)  # the viewer subscribed throughout
        # the server forwards from its own process: the last batches may still be on the way
        deadline = time.monotonic() + 30
        while not viewer.received[TRUTH_TOPIC] and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        viewer.stop()
        stats = server.close()
    run_sil(scn, tmp_path / "alone")  # no --live at all
    watched = _messages(tmp_path / "watched" / "trace.mcap")
    alone = _messages(tmp_path / "alone" / "trace.mcap")
    first = _messages(tmp_path / "first" / "trace.mcap")

    got = viewer.received[TRUTH_TOPIC]
    assert got and stats.served >= len(got), (stats, viewer.error)
    assert stats.runs == 2
    in_trace = {(t, d) for t, _p, d in watched[TRUTH_TOPIC]}
    assert set(got) <= in_trace  # what the viewer saw is the trace's, log times included
    assert len(got) == len(in_trace) or stats.thinned > 0  # all, or the thinning counted

    assert watched.keys() == alone.keys() == first.keys()
    ctrl_id = frame_id("TELEMETRY_CTRL", scn.node_id)
    traces = [tmp_path / d / "trace.mcap" for d in ("watched", "alone", "first")]
    origins = [open_trace(t).origin_ns for t in traces]
    assert all(origins)  # each run on its own wall-clock start
    runs = (watched, alone, first)
    for topic in alone:
        # the same messages at the same virtual times (log time - the run's start) on
        # every channel
        virtual = [[t - o for t, _p, _d in r[topic]] for r, o in zip(runs, origins, strict=True)]
        assert virtual[0] == virtual[1] == virtual[2], topic
        # and the same contents, but for what two runs without a viewer differ in already:
        # the tick's measured execution time (telemetry's exec_time_us, bytes 6-7 of its
        # TELEMETRY_CTRL frame) and the stamps of the wall clock
        dw, da = messages(traces[0], topic), messages(traces[1], topic)
        for jw, ja in zip(dw, da, strict=True):
            for j in (jw, ja):
                j.pop("header", None)
                j.pop("timestamp", None)
                if topic == TELEMETRY_TOPIC:
                    j.pop("exec_time_us")
                elif topic == frames_topic("sil") and j["id"] == ctrl_id:
                    j["data"] = list(j["data"])[:6]
            assert jw == ja, topic
    # publish times of frames are the wall clock of the run: two runs without a viewer
    # already differ there, so they are not compared
    frames = frames_topic("sil")
    assert [p for _t, p, _d in first[frames]] != [p for _t, p, _d in alone[frames]]


def test_hil_run_live_cli_sil(tmp_path: Path) -> None:
    """`hil run --live PORT` prints where to connect and, at the end, what it served."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = subprocess.run([sys.executable, "-m", "hil.cli", "run", "--mode", "sil", str(SCENARIO),
                        "--out", str(tmp_path / "r"), "--live", str(port)],
                       capture_output=True, text=True, cwd=REPO, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"ws://localhost:{port}" in r.stdout
    assert re.search(r"live: 0 messages served over 1 run\(s\)", r.stdout), r.stdout


@pytest.mark.hil
def test_hil_viewer_receives_truth_during_the_run(tmp_path: Path) -> None:
    """A lockstep run over vcan with --live: a viewer connects after the start, gets
    /plant/truth while the run is still going, and the run passes as without it."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(SCENARIO),
                             "--out", str(tmp_path / "r"), "--live", str(port), "--runs-only"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=REPO)
    viewer = Viewer(f"ws://127.0.0.1:{port}", lambda t: t == TRUTH_TOPIC, 300)
    viewer.start()
    try:
        assert viewer.first[TRUTH_TOPIC].wait(600), viewer.error
        assert proc.poll() is None  # received during the run, not after it
    finally:
        viewer.stop()
        out, _ = proc.communicate(timeout=900)
    assert proc.returncode == 0, out
    served = int(re.search(r"live: ([\d,]+) messages served", out)[1].replace(",", ""))
    assert served >= len(viewer.received[TRUTH_TOPIC]) > 0, out
    trace = _messages(tmp_path / "r" / "trace.mcap")
    assert set(viewer.received[TRUTH_TOPIC]) <= {(t, d) for t, _p, d in trace[TRUTH_TOPIC]}
