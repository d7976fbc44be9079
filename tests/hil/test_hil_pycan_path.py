"""The plant's node and the recorder through python-can's Bus (the path of every interface
but SocketCAN, forced here on vcan with FORCEHIL_PYCAN=1): a Table 1 run passes with the
same measurements as the raw-socket path, to the bit (lockstep: virtual time)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from plant_emulator.lockstep import PYCAN_ENV
from tests.hil.test_hil_rig_faults import ROOT, SCENARIO
from tests.hil.trace_read import topic_counts

pytestmark = pytest.mark.hil


def _run(out: Path, pycan: bool) -> dict:
    env = {**os.environ, PYCAN_ENV: "1" if pycan else "0"}
    r = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out",
                        str(out), "--channel", "vcan1"], cwd=ROOT, text=True,
                       capture_output=True, env=env, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads((out / "summary.json").read_text())


def test_python_can_path_gives_the_raw_paths_measurements_to_the_bit(tmp_path, firmware_exe):
    raw = _run(tmp_path / "raw", pycan=False)
    py = _run(tmp_path / "pycan", pycan=True)
    assert (raw["metrics"]["bus_io"], py["metrics"]["bus_io"]) == ("socket", "python-can")
    assert (raw["bus"]["listener"], py["bus"]["listener"]) == ("can_spool", "pylisten")
    assert py["verdict"] == raw["verdict"] == "PASS"
    # JSON keeps a float's repr: equal text is equal bits
    assert json.dumps(py["measurements"]) == json.dumps(raw["measurements"])
    assert py["metrics"]["ticks"] == raw["metrics"]["ticks"] == raw["metrics"]["ticks_planned"]
    # the python-can listener recorded the whole run, as can_spool did
    counts = topic_counts(tmp_path / "pycan" / "trace.mcap")
    assert counts["/plant/truth"] == py["metrics"]["ticks"]
    assert py["bus"]["frames_plant"] == raw["bus"]["frames_plant"]
    assert py["bus"]["listener_end_record"] and py["bus"]["kernel_drops"] == 0
    # and its trace checks against the loop's counters, as can_spool's does
    v = subprocess.run([sys.executable, "-m", "hil.cli", "trace", "verify",
                        str(tmp_path / "pycan" / "trace.mcap")], cwd=ROOT, text=True,
                       capture_output=True)
    assert v.returncode == 0, v.stdout + v.stderr
