"""The Table 1 suite as real HIL runs over vcan: C firmware process <-> Python plant."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.scenario import load_scenario
from hil.trace.format import frames_topic
from tests.hil.paper_suite import assert_traces_whole_and_in_order, run_suite
from tests.hil.trace_read import messages, topic_counts

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "scenarios" / "paper" / "table1"
pytestmark = pytest.mark.hil


@pytest.fixture(scope="module")
def table1(tmp_path_factory: pytest.TempPathFactory, firmware_exe: Path) -> tuple[int, Path, str]:
    return run_suite(tmp_path_factory.mktemp("table1"), "table1")


def test_suite_passes_and_prints_verdict_table(table1):
    code, out, stdout = table1
    assert code == 0, stdout
    assert "suite table1: PASS" in stdout
    assert "settling_shortens_as_mn_rfob_grows_ktn1.0" in stdout
    assert "trace.mcap" in stdout
    # the bus load per tick: SENSOR, ACTUATION and two telemetry frames a tick (decimation
    # 1), a few STATUS and UDS frames more; the worst-case bits as the bitrate check counts
    line = next(x for x in stdout.splitlines() if x.startswith("bus load table1_ktn1.0_mn1.0:"))
    s = json.loads((out / "table1_ktn1.0_mn1.0" / "summary.json").read_text())
    per_tick = s["bus"]["frames_recorded"] / s["metrics"]["ticks"]
    assert 4.0 <= per_tick < 4.1
    assert f"{per_tick:.2f} frames a tick, at most {per_tick * 135:.0f} bits: " \
        f"{per_tick * 135 / 1e-4 / 1e6:.2f} Mbit/s at 100 us a tick" in line


@pytest.mark.parametrize("name,expected_n", [("table1_ktn1.0_mn1.0", 0.1),
                                             ("table1_ktn0.8_mn1.0", 0.125),
                                             ("table1_ktn1.2_mn1.0", 0.1 / 1.2)])
def test_steady_state_from_the_plant_truth_in_the_trace(table1, name, expected_n):
    _, out, _ = table1
    truth = messages(out / name / "trace.mcap", "/plant/truth")
    t = np.array([m["t_s"] for m in truth])
    f = np.array([m["force_true_n"] for m in truth])
    assert t[-1] == pytest.approx(2.0 - 1e-4)
    ss = f[(t >= 1.5)].mean()
    assert ss == pytest.approx(expected_n, rel=0.005)


def test_trace_has_every_frame_both_directions(table1):
    _, out, _ = table1
    run = out / "table1_ktn1.0_mn1.0"
    summary = json.loads((run / "summary.json").read_text())
    counts = topic_counts(run / "trace.mcap")
    m = summary["metrics"]
    frames_on = frames_topic(summary["metadata"]["channel"])  # the suite's runs share vcan0..
    # the recorder's own listener: every frame on the bus, none lost; while the loop
    # counted, the same frames per direction as the loop's own counters
    bus = summary["bus"]
    assert counts[frames_on] == bus["frames_recorded"]
    assert bus["kernel_drops"] == 0
    assert (bus["window_frames_plant"], bus["window_frames_drive"]) == (m["frames_tx"],
                                                                        m["frames_rx"])
    assert counts["/plant/truth"] == m["ticks"] == 20000
    frames = messages(run / "trace.mcap", frames_on)
    ids = [fr["id"] for fr in frames]
    assert ids.count(0x21) == 20000  # SENSOR, one per tick
    assert ids.count(0x31) == 20000  # ACTUATION, one per SENSOR
    # the drive's own counters: nothing late, missing or malformed in a clean run
    assert m["drive_counters"] == {"late": 0, "missing": 0, "malformed": 0}
    assert counts["/drive/telemetry"] >= 19990
    n_specs = len(load_scenario(ROOT / "scenarios/paper/table1/ktn1.0_mn1.0.toml").specs)
    assert counts["/hil/verdicts"] == len(summary["measurements"]) == n_specs


def test_settling_time_shortens_as_mn_rfob_grows(table1):
    _, out, _ = table1
    suite = json.loads((out / "suite.json").read_text())
    ts = [next(x["value"] for x in suite["runs"][f"table1_ktn1.0_mn{m}"]["measurements"]
               if x["name"] == "settling") for m in ("0.8", "1.0", "1.2")]
    assert ts[0] > ts[1] > ts[2]


def test_scenario_parameters_went_to_the_drive_over_uds(table1):
    _, out, _ = table1
    run = out / "table1_ktn0.8_mn1.0"
    summary = json.loads((run / "summary.json").read_text())
    # kt_rfob = 12 is not the drive's default (15): only UDS can have set it, and the
    # steady state of 0.125 N above shows the drive ran with it
    assert "kt_rfob_n_per_a" in summary["parameters"]["firmware_written_over_uds"]
    logs = [m["message"] for m in messages(run / "trace.mcap", "/hil/log")]
    assert any("parameters set over UDS" in x and "read back equal" in x for x in logs)


def test_runs_side_by_side_measure_what_a_run_alone_does(table1, tmp_path):
    """The suite ran its scenarios two at a time (one per VM CPU, each on its own vcan);
    lockstep keeps virtual time, so a run alone gives the same measurements to the bit."""
    code, out, stdout = table1
    assert code == 0, stdout
    channels = {json.loads((out / n / "summary.json").read_text())["metadata"]["channel"]
                for n in ("table1_ktn0.8_mn0.8", "table1_ktn1.0_mn1.0", "table1_ktn1.2_mn1.2")}
    assert len(channels) > 1, channels  # they did run side by side
    name = "table1_ktn1.0_mn1.0"
    r = subprocess.run([sys.executable, "-m", "hil.cli", "run",
                        str(TABLE1 / f"{name.removeprefix('table1_')}.toml"),
                        "--out", str(tmp_path / name)], capture_output=True, text=True,
                       cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    alone = json.loads((tmp_path / name / "summary.json").read_text())["measurements"]
    in_suite = json.loads((out / name / "summary.json").read_text())["measurements"]
    assert [(m["name"], m["value"]) for m in alone] == [(m["name"], m["value"])
                                                        for m in in_suite]


def test_suite_prints_where_its_time_went(table1):
    _, _, stdout = table1
    tail = stdout[stdout.index("\ntime: "):]
    for phase in ("predictions", "runs: 9", "loop", "params", "recorder_catch_up", "specs"):
        assert phase in tail, tail


def test_the_traces_are_whole_and_in_order(table1):
    assert_traces_whole_and_in_order(table1[1], 9, "table1_ktn0.8_mn1.2")
