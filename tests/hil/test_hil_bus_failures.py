"""The bus fails mid-run: the controller goes bus-off or error passive (exit 33), the
interface goes away (exit 34). Each names the bus and the cause, with no traceback, and
the trace written so far opens. On both per-tick paths: SocketCAN's raw socket (with the
C block) and python-can's Bus (FORCEHIL_PYCAN=1)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from plant_emulator.lockstep import CAN_FRAME, PYCAN_ENV
from protocols.errframes import ERR_FLAG
from tests.hil.test_hil_rig_faults import ROOT, SCENARIO, TICKS, _wait_for_blocks
from tests.hil.trace_read import messages, topic_counts

pytestmark = pytest.mark.hil
CHANNEL = "vcan1"
# error frames as a CAN controller's driver sends them (linux/can/error.h)
BUS_OFF = (ERR_FLAG | 0x040, bytes(8))
TX_PASSIVE = (ERR_FLAG | 0x004, bytes((0, 0x20, 0, 0, 0, 0, 0, 0)))
TX_WARNING = (ERR_FLAG | 0x004, bytes((0, 0x08, 0, 0, 0, 0, 0, 0)))


def _start(out: Path, pycan: bool) -> subprocess.Popen[str]:
    env = {**os.environ, PYCAN_ENV: "1" if pycan else "0"}
    return subprocess.Popen([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out",
                             str(out), "--channel", CHANNEL, "--set", "scenario.duration_s=20"],
                            cwd=ROOT, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env)


def _inject(*frames: tuple[int, bytes]) -> None:
    with socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
        s.bind((CHANNEL,))
        for cid, data in frames:
            s.send(CAN_FRAME.pack(cid, len(data), data))


def _ended(p: subprocess.Popen[str], out: Path) -> tuple[str, str, dict]:
    stdout, stderr = p.communicate(timeout=600)
    assert "Traceback" not in stdout + stderr, stdout + stderr
    return stdout, stderr, json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("pycan", [False, True], ids=["raw", "python-can"])
@pytest.mark.parametrize(("frame", "said"), [(BUS_OFF, "bus-off"),
                                             (TX_PASSIVE, "controller, TX error passive")],
                         ids=["bus-off", "error-passive"])
def test_bus_off_or_error_passive_stops_the_run_exit_33(tmp_path, firmware_exe, pycan,
                                                        frame, said):
    out = tmp_path / "run"
    p = _start(out, pycan)
    _wait_for_blocks(out, CHANNEL)
    _inject(TX_WARNING, frame)  # a warning alone does not stop a run
    stdout, stderr, summary = _ended(p, out)
    assert p.returncode == 33, stdout + stderr
    assert f"CAN bus {CHANNEL}: the controller reported {said}" in stdout, stdout
    assert summary["error_part"] == "bus" and summary["error_exit_code"] == 33
    assert summary["metrics"]["bus_io"] == ("python-can" if pycan else "socket")
    assert summary["bus"]["listener"] == ("pylisten" if pycan else "can_spool")
    trace = out / "trace.mcap"
    assert 0 < topic_counts(trace)["/plant/truth"] < TICKS
    events = [m["label"] for m in messages(trace, "/scenario/events")
              if m["kind"] == "can_error"]
    assert events[-2:] == ["controller, TX error warning", said]


@pytest.mark.parametrize("pycan", [False, True], ids=["raw", "python-can"])
def test_interface_going_down_stops_the_run_exit_34(tmp_path, firmware_exe, pycan):
    out = tmp_path / "run"
    p = _start(out, pycan)
    _wait_for_blocks(out, CHANNEL)
    subprocess.run(["ip", "link", "set", CHANNEL, "down"], check=True)
    try:
        stdout, stderr, summary = _ended(p, out)
    finally:
        subprocess.run(["ip", "link", "set", CHANNEL, "up"], check=True)
    assert p.returncode == 34, stdout + stderr
    assert f"CAN bus {CHANNEL} went away during the run" in stdout, stdout
    assert "ENETDOWN" in stdout
    assert summary["error_part"] == "bus" and summary["error_exit_code"] == 34
    # what was recorded up to then is a trace that opens, index and all
    counts = topic_counts(out / "trace.mcap")
    assert 0 < counts["/plant/truth"] <= summary["metrics"]["ticks"]
    assert counts[f"/can/{CHANNEL}/frames"] > 0
