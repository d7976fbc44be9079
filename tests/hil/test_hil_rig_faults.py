"""A broken rig: the firmware dies mid-run, the user presses Ctrl-C."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.hil.trace_read import messages, topic_counts

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
pytestmark = pytest.mark.hil


TICKS = 200_000  # a long run (20 s simulated), so that it is surely cut mid-way


def _start_run(out: Path, channel: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out",
                             str(out), "--channel", channel, "--set", "scenario.duration_s=20"],
                            cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _firmware_pids(channel: str) -> list[int]:
    r = subprocess.run(["pgrep", "-f", f"forcehil-fw --channel {channel} "],
                       capture_output=True, text=True)
    return [int(p) for p in r.stdout.split()]


def _wait_for_ticks(out: Path, channel: str, timeout_s: float = 300.0) -> None:
    """Wait until the firmware runs and the trace holds its first chunks of ticks (inside
    the test VM everything runs 15-30 times slower than natively)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        trace = out / "trace.mcap"
        if _firmware_pids(channel) and trace.exists() and trace.stat().st_size > 100_000:
            return
        time.sleep(0.1)
    raise AssertionError("the run did not get going")


def test_killing_the_firmware_mid_run_exits_2_and_names_it(tmp_path, firmware_exe):
    out = tmp_path / "run"
    p = _start_run(out, "vcan1")
    _wait_for_ticks(out, "vcan1")
    for pid in _firmware_pids("vcan1"):
        subprocess.run(["kill", "-KILL", str(pid)])
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 2, stdout + stderr
    assert "firmware" in stdout and "SIGKILL" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"] == "ERROR" and summary["error_part"] == "firmware"
    # the trace written up to then opens, with its index, and says what happened
    counts = topic_counts(out / "trace.mcap")
    assert 0 < counts["/plant/truth"] < TICKS
    logs = [m["message"] for m in messages(out / "trace.mcap", "/hil/log")]
    assert any("SIGKILL" in m for m in logs)


def test_ctrl_c_stops_everything_and_finishes_the_trace(tmp_path, firmware_exe):
    out = tmp_path / "run"
    p = _start_run(out, "vcan1")
    _wait_for_ticks(out, "vcan1")
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 130, stdout + stderr
    assert _firmware_pids("vcan1") == []
    counts = topic_counts(out / "trace.mcap")
    assert 0 < counts["/plant/truth"] < TICKS
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and "SIGINT" in summary["error"]
