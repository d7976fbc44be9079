"""A broken rig: the firmware, the recorder or its bus listener dies mid-run, the user
presses Ctrl-C; the trace holds everything the run recorded and verifies."""

from __future__ import annotations

import contextlib
import json
import os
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


def _start_run(out: Path, channel: str, session: bool = False) -> subprocess.Popen[str]:
    """``session``: in a process group of its own, as a terminal runs a command."""
    return subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out",
                             str(out), "--channel", channel, "--set", "scenario.duration_s=20"],
                            cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=session)


def _listener_pids(channel: str) -> list[int]:
    r = subprocess.run(["pgrep", "-f", f"can_spool listen --channel {channel} "],
                       capture_output=True, text=True)
    return [int(p) for p in r.stdout.split()]


def _recorder_pid(run: subprocess.Popen[str]) -> int:
    """The recorder: the child of `hil run` forked from it (same command line)."""
    r = subprocess.run(["pgrep", "-P", str(run.pid)], capture_output=True, text=True)
    for pid in map(int, r.stdout.split()):
        with contextlib.suppress(OSError):
            if b"hil.cli" in Path(f"/proc/{pid}/cmdline").read_bytes():
                return pid
    raise AssertionError("no recorder process under hil run")


def _wait_for_blocks(out: Path, channel: str, blocks: int = 2, timeout_s: float = 300.0) -> None:
    """Wait until the loop has handed ``blocks`` blocks of ticks (2,000 each) to the
    recorder: its journal holds them (the trace itself lags, in 1 MiB chunks)."""
    deadline = time.monotonic() + timeout_s
    journal = out / "trace.journal"
    while time.monotonic() < deadline:
        if _firmware_pids(channel) and journal.exists() and \
                journal.stat().st_size > blocks * 2000 * 97:
            return
        time.sleep(0.05)
    raise AssertionError("the run did not get going")


def _verify(trace: Path) -> tuple[int, str]:
    r = subprocess.run([sys.executable, "-m", "hil.cli", "trace", "verify", str(trace)],
                       cwd=ROOT, text=True, capture_output=True)
    return r.returncode, r.stdout + r.stderr


def _firmware_pids(channel: str) -> list[int]:
    r = subprocess.run(["pgrep", "-f", f"forcehil-fw --channel {channel} "],
                       capture_output=True, text=True)
    return [int(p) for p in r.stdout.split()]


def test_killing_the_firmware_mid_run_exits_2_and_names_it(tmp_path, firmware_exe):
    out = tmp_path / "run"
    p = _start_run(out, "vcan1")
    _wait_for_blocks(out, "vcan1")
    for pid in _firmware_pids("vcan1"):
        subprocess.run(["kill", "-KILL", str(pid)])
    stdout, stderr = p.communicate(timeout=600)
    assert p.returncode == 2, stdout + stderr
    assert "firmware" in stdout and "SIGKILL" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"] == "ERROR" and summary["error_part"] == "firmware"
    # the trace written up to then opens, with its index, and says what happened
    counts = topic_counts(out / "trace.mcap")
    assert 0 < counts["/plant/truth"] < TICKS
    logs = [m["message"] for m in messages(out / "trace.mcap", "/hil/log")]
    assert any("SIGKILL" in m for m in logs)
    # the loop's counting window closed where it stopped: nothing was lost, so it verifies
    code, text = _verify(out / "trace.mcap")
    assert code == 0, text


def test_ctrl_c_stops_everything_and_finishes_the_trace(tmp_path, firmware_exe):
    out = tmp_path / "run"
    p = _start_run(out, "vcan1")
    _wait_for_blocks(out, "vcan1")
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=600)
    assert p.returncode == 130, stdout + stderr
    assert _firmware_pids("vcan1") == []
    counts = topic_counts(out / "trace.mcap")
    assert 0 < counts["/plant/truth"] < TICKS
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and "SIGINT" in summary["error"]
    code, text = _verify(out / "trace.mcap")
    assert code == 0, text


def test_ctrl_c_to_the_process_group_keeps_the_end_of_the_bus_record(tmp_path, firmware_exe):
    # what a terminal does: SIGINT to every process of the foreground group; the listener
    # is not among them and records the loop's frames to its last tick
    out = tmp_path / "run"
    p = _start_run(out, "vcan1", session=True)
    _wait_for_blocks(out, "vcan1")
    assert _listener_pids("vcan1")
    os.killpg(p.pid, signal.SIGINT)
    stdout, stderr = p.communicate(timeout=600)
    assert p.returncode == 130, stdout + stderr
    assert _listener_pids("vcan1") == [] and _firmware_pids("vcan1") == []
    code, text = _verify(out / "trace.mcap")
    assert code == 0, text
    counts = topic_counts(out / "trace.mcap")
    summary = json.loads((out / "summary.json").read_text())
    assert counts["/plant/truth"] == summary["metrics"]["ticks"]
    assert not (out / "trace.journal").exists() and not (out / "trace.spool").exists()


def test_killing_the_recorder_mid_run_loses_nothing(tmp_path, firmware_exe):
    out = tmp_path / "run"
    p = _start_run(out, "vcan1")
    _wait_for_blocks(out, "vcan1")
    os.kill(_recorder_pid(p), signal.SIGKILL)
    stdout, stderr = p.communicate(timeout=600)
    assert p.returncode == 2, stdout + stderr
    assert "recorder" in stdout and "SIGKILL" in stdout and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error_part"] == "recorder" and summary["trace_rebuilt"]
    # written anew from the journal and the spool: every tick and frame, and it verifies
    code, text = _verify(out / "trace.mcap")
    assert code == 0, text
    counts = topic_counts(out / "trace.mcap")
    assert counts["/plant/truth"] == summary["metrics"]["ticks"] > 4000
    assert counts["/can/vcan1/frames"] == summary["bus"]["frames_recorded"]
    assert not (out / "trace.journal").exists() and not (out / "trace.spool").exists()


def test_killing_the_bus_listener_stops_the_run_within_a_block(tmp_path, firmware_exe):
    out = tmp_path / "run"
    p = _start_run(out, "vcan1")
    _wait_for_blocks(out, "vcan1")
    (pid,) = _listener_pids("vcan1")
    t_kill = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    stdout, stderr = p.communicate(timeout=600)
    took = time.monotonic() - t_kill
    assert p.returncode == 2, stdout + stderr
    assert "can_spool" in stdout and "SIGKILL" in stdout and "at t = " in stdout
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error_part"] == "bus listener"
    # the loop stops within one block of ticks (2,000) of the listener's death
    died_tick = round(float(stdout.split("bus listener at t = ")[1].split(" s")[0]) / 1e-4)
    after = summary["metrics"]["ticks"] - died_tick
    print(f"listener killed: run exited 2 after {took:.1f} s, the loop ran {after} ticks "
          "past the listener's death")
    assert 0 <= after <= 2000
    # the trace says what it lacks: no frames after the listener died
    code, text = _verify(out / "trace.mcap")
    assert code == 1, text
    assert "can_spool" in text and "have no SENSOR frame" in text
