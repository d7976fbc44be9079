"""`hil run --drive external`: a drive the harness did not start (the Linux firmware, started
here on its own at another node id) runs Table 1 through the rig, twice, and is left disabled; no
drive at the node id is a rig error that says so."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.hil

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
CHANNEL = "vcan1"
NODE = 4


def _run(out: Path, node: int) -> subprocess.CompletedProcess[str]:
    # output to files: the recorder's processes outlive `hil run` by a moment, and a pipe
    # they inherited would hold subprocess.run until they close it
    out.mkdir(parents=True, exist_ok=True)
    log = out / "hil-run.log"
    with log.open("w") as f:
        p = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out",
                            str(out), "--channel", CHANNEL, "--drive", "external",
                            "--node-id", str(node)], cwd=ROOT, stdout=f,
                           stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, timeout=900)
    return subprocess.CompletedProcess(p.args, p.returncode, log.read_text(), "")


def test_table1_on_a_drive_the_harness_did_not_start(tmp_path, firmware_exe):
    # its own watchdog must outlast a round trip of the emulated machine
    fw_log = (tmp_path / "firmware.log").open("w")
    fw = subprocess.Popen([str(firmware_exe), "--channel", CHANNEL, "--node-id", str(NODE),
                           "--watchdog-timeout-ms", "60000"], stdout=fw_log,
                          stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        # twice: the second run's ticks start at 0 again, a new session for the drive
        for name in ("run", "again"):
            out = _run(tmp_path / name, NODE)
            assert out.returncode == 0, out.stdout + out.stderr
            summary = json.loads((tmp_path / name / "summary.json").read_text())
            assert summary["verdict"] == "PASS"
            assert summary["metrics"]["drive_last_state"] == "IDLE"  # left disabled
            assert summary["metrics"]["drive_counters"]["late"] == 0
            assert fw.poll() is None  # and still running: the harness does not own it
    finally:
        fw.terminate()
        fw.wait(timeout=10)
        fw_log.close()


def test_no_drive_at_the_node_id_is_named(tmp_path):
    out = _run(tmp_path / "run", 7)
    assert out.returncode == 2
    assert "no drive answers at node id 7 on vcan1" in out.stdout
