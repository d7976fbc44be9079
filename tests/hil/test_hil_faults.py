"""Faults over real SocketCAN: the fault suite (each bus fault class into a running Table 1
scenario), a firmware that hangs (SIGSTOP) and a recorder that crashes mid-run."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.trace.model import open_trace
from hil.trace.rejudge import check
from hil.trace.verify import verify
from tests.hil.trace_read import messages, topic_counts

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
CHANNEL = "vcan2"
pytestmark = pytest.mark.hil


def _children(pid: int) -> list[tuple[int, str]]:
    r = subprocess.run(["pgrep", "-a", "-P", str(pid)], capture_output=True, text=True)
    return [(int(p), cmd) for p, _, cmd in (ln.partition(" ") for ln in r.stdout.splitlines())]


def _firmware_pids() -> list[int]:
    r = subprocess.run(["pgrep", "-f", f"forcehil-fw --channel {CHANNEL} "],
                       capture_output=True, text=True)
    return [int(p) for p in r.stdout.split()]


def _start_and_wait(out: Path) -> subprocess.Popen[str]:
    p = subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out",
                          str(out), "--channel", CHANNEL, "--set", "scenario.duration_s=20"],
                         cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    trace = out / "trace.mcap"
    while time.monotonic() < deadline:
        if _firmware_pids() and trace.exists() and trace.stat().st_size > 100_000:
            return p
        time.sleep(0.1)
    p.kill()
    raise AssertionError("the run did not get going")


def test_fault_suite_safe_state_and_recovery(tmp_path, firmware_exe):
    r = subprocess.run([sys.executable, "-m", "hil.cli", "suite", "faults", "--out",
                        str(tmp_path), "--channel", CHANNEL, "--no-report"],
                       capture_output=True, text=True, cwd=ROOT, timeout=3000)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "suite faults: PASS" in r.stdout
    assert _firmware_pids() == []
    runs = sorted(p.parent for p in tmp_path.glob("*/*/summary.json"))
    assert len(runs) == 8
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        assert summary["verdict"] == "PASS", run
        assert summary["metrics"]["bus_faults"]["injected"], run
        kinds = {m["kind"] for m in messages(run / "trace.mcap", "/scenario/events")}
        assert any(k.endswith("_end") for k in kinds), (run, kinds)  # window start and end
        assert topic_counts(run / "trace.mcap")["/plant/truth"] == 3000
        # the stored trace alone gives the run's verdicts (drive_state is in the truth)
        res = check(open_trace(run / "trace.mcap"))
        assert res.differences == [], (run, res.differences)
        assert {m.name: m.outcome for m in res.measurements} == {
            m["name"]: m["outcome"] for m in summary["measurements"]}, run
        rep = verify(run / "trace.mcap")
        assert rep.ok, (run, rep.problems)
        assert any("injected bus faults" in n for n in rep.notes), (run, rep.notes)
        assert summary["bus"]["kernel_drops"] == 0, run


def test_stopped_firmware_is_not_answering(tmp_path, firmware_exe):
    out = tmp_path / "run"
    p = _start_and_wait(out)
    for pid in _firmware_pids():
        subprocess.run(["kill", "-STOP", str(pid)])
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 2, stdout + stderr
    assert "firmware not answering" in stdout and "stopped" in stdout
    assert _firmware_pids() == []  # the stopped process was killed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error_part"] == "firmware"
    assert 0 < topic_counts(out / "trace.mcap")["/plant/truth"] < 200_000


def test_recorder_crash_ends_the_run_and_the_trace_recovers(tmp_path, firmware_exe):
    out = tmp_path / "run"
    p = _start_and_wait(out)
    rec = [pid for pid, cmd in _children(p.pid) if "forcehil-fw" not in cmd]
    assert rec, _children(p.pid)
    for pid in rec:
        subprocess.run(["kill", "-KILL", str(pid)])
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 2, stdout + stderr
    # the harness's own children were the recorder and its bus listener: either is named
    assert "recorder" in stdout or "bus listener" in stdout, stdout
    assert _firmware_pids() == []
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error_part"] in ("recorder", "bus listener") and summary["verdict"] == "ERROR"
    # the trace survives: rebuilt by the run from its journal, or recovered afterwards
    if summary.get("trace_rebuilt"):
        assert topic_counts(out / "trace.mcap")["/plant/truth"] > 0
        return
    r = subprocess.run([sys.executable, "-m", "hil.cli", "trace", "recover",
                        str(out / "trace.mcap")], capture_output=True, text=True, cwd=ROOT,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert topic_counts(out / "trace.recovered.mcap")["/plant/truth"] > 0
