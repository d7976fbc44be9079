"""`--drive external`: a drive the harness did not start (the Linux firmware with a boot
stage, started here on its own at another node id) runs the Table 1 suite through a rig file,
and a Table 1 run on the bus python-can's configuration file alone names, and is left
disabled; its version and board are in summary.json. The start-up failures have their own
exit codes: no drive at the node id (31), another board than the rig names (32)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

import protocols
from hil.rig import EXIT_NO_DRIVE, EXIT_WRONG_BOARD

pytestmark = pytest.mark.hil

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
CHANNEL = "vcan1"
NODE = 4
BOARDS = protocols.load_boards()  # the Linux port's boot stage reports "linux"


def _run(out: Path, home: Path, *rig: str) -> subprocess.CompletedProcess[str]:
    # output to files: the recorder's processes outlive `hil run` by a moment, and a pipe
    # they inherited would hold subprocess.run until they close it
    out.mkdir(parents=True, exist_ok=True)
    log = out / "hil-run.log"
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
    env["HOME"] = str(home)  # python-can's configuration files live there
    with log.open("w") as f:
        p = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out",
                            str(out), "--drive", "external", *rig], cwd=ROOT, env=env,
                           stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                           timeout=900)
    return subprocess.CompletedProcess(p.args, p.returncode, log.read_text(), "")


@pytest.fixture(scope="module")
def drive(firmware_exe: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[
        subprocess.Popen[bytes]]:
    d = tmp_path_factory.mktemp("drive")
    # its own watchdog must outlast a round trip of the emulated machine; --flash: a boot
    # stage, so that it has a board id to report
    with (d / "firmware.log").open("w") as log:
        fw = subprocess.Popen([str(firmware_exe), "--channel", CHANNEL, "--node-id", str(NODE),
                               "--watchdog-timeout-ms", "60000", "--flash",
                               str(d / "drive.flash")], stdout=log, stderr=subprocess.STDOUT,
                              stdin=subprocess.DEVNULL)
        try:
            time.sleep(1.0)
            yield fw
        finally:
            fw.terminate()
            fw.wait(timeout=10)


def _check_run(summary: dict, drive: subprocess.Popen[bytes]) -> None:
    assert summary["verdict"] == "PASS"
    assert summary["metadata"]["channel"] == CHANNEL
    assert summary["metadata"]["drive_version"] == "1.0.0"
    assert summary["metadata"]["drive_board_id"] == f"0x{BOARDS['linux']:08X}"
    assert summary["metrics"]["drive_last_state"] == "IDLE"  # left disabled
    assert summary["metrics"]["drive_counters"]["late"] == 0
    assert drive.poll() is None  # and still running: the harness does not own it


def test_table1_suite_through_a_rig_file_on_a_drive_the_harness_did_not_start(drive,
                                                                              tmp_path):
    """Every Table 1 scenario, one after another on the one drive the rig names; each run
    is a new session for it (ticks from 0 again)."""
    rig = tmp_path / "bench.toml"
    rig.write_text(f'[rig]\ninterface = "socketcan"\nchannel = "{CHANNEL}"\nnode_id = {NODE}\n'
                   'drive = "external"\n')
    out = tmp_path / "suite"
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
    env["HOME"] = str(tmp_path)
    with (tmp_path / "suite.log").open("w") as f:
        p = subprocess.run([sys.executable, "-m", "hil.cli", "suite", "paper/table1", "--out",
                            str(out), "--rig", str(rig), "--no-report"], cwd=ROOT, env=env,
                           stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                           timeout=3600)
    log = (tmp_path / "suite.log").read_text()
    assert p.returncode == 0, log
    assert "suite table1: PASS" in log
    runs = sorted(out.rglob("summary.json"))
    assert len(runs) == len(sorted((SCENARIO.parent).glob("ktn*.toml"))) == 9, runs
    for f in runs:
        _check_run(json.loads(f.read_text()), drive)


def test_table1_run_on_the_bus_the_configuration_file_names(drive, tmp_path):
    canrc = tmp_path / "canrc"
    canrc.mkdir()
    (canrc / ".canrc").write_text(f"[default]\ninterface = socketcan\nchannel = {CHANNEL}\n")
    out = _run(tmp_path / "again", canrc, "--node-id", str(NODE))  # no bus option given
    assert out.returncode == 0, out.stdout + out.stderr
    _check_run(json.loads((tmp_path / "again" / "summary.json").read_text()), drive)


def test_param_dump_on_the_bus_the_configuration_file_names(drive, tmp_path):
    (tmp_path / ".canrc").write_text(f"[default]\ninterface = socketcan\nchannel = {CHANNEL}\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
    env["HOME"] = str(tmp_path)
    out = subprocess.run([sys.executable, "-m", "hil.cli", "param", "dump", "--node-id",
                          str(NODE), "--timeout-s", "20"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert len(out.stdout.splitlines()) == len(protocols.load_params())
    # the same from CAN_INTERFACE / CAN_CHANNEL, python-can's environment variables
    (tmp_path / ".canrc").unlink()
    env.update(CAN_INTERFACE="socketcan", CAN_CHANNEL=CHANNEL)
    out = subprocess.run([sys.executable, "-m", "hil.cli", "param", "get", "period_s",
                          "--node-id", str(NODE), "--timeout-s", "20"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "period_s = 9.99999975e-05" in out.stdout, out.stderr


def test_another_board_than_the_rig_names_is_refused(drive, tmp_path):
    other = BOARDS["stm32g474"]
    out = _run(tmp_path / "run", tmp_path, "-c", CHANNEL, "--node-id", str(NODE),
               "--board-id", hex(other))
    assert out.returncode == EXIT_WRONG_BOARD, out.stdout
    assert (f"drive: the drive at node id {NODE} on socketcan:{CHANNEL} is board "
            f"0x{BOARDS['linux']:08X}, the rig expects 0x{other:08X}") in out.stdout
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["verdict"] == "ERROR" and summary["error_exit_code"] == EXIT_WRONG_BOARD
    assert summary["metrics"]["ticks"] == 0  # refused before the first tick
    assert drive.poll() is None


def test_no_drive_at_the_node_id_is_named(tmp_path):
    out = _run(tmp_path / "run", tmp_path, "-c", CHANNEL, "--node-id", "7")
    assert out.returncode == EXIT_NO_DRIVE, out.stdout
    assert f"drive: no drive answers at node id 7 on socketcan:{CHANNEL}: no STATUS" \
        in out.stdout
    assert "Traceback" not in out.stdout
