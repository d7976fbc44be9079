"""Wall-clock mode: the pacing loop natively, the full HIL loop over vcan (functional)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from hil.scenario import load_scenario
from hil.signals import RunSignals
from hil.specs import evaluate_all
from plant_emulator.wallclock import pace, realtime_setup

ROOT = Path(__file__).resolve().parents[2]


def test_pacing_keeps_the_mean_rate() -> None:
    st = pace(2000, 1e-3).to_dict()  # 2 s would be long; 1 kHz for 2 s worth of ticks
    assert abs(st["rate_error_pct"]) < 1.0
    assert st["lateness_p50_us"] < 1000


def test_realtime_setup_reports_refusals() -> None:
    rep = realtime_setup(cpu=10_000)
    assert rep.refused and "CPU pinning" in rep.refused[0]
    os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))


def test_latency_specs_on_the_signal(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('[scenario]\nduration_s = 0.01\n[firmware]\nperiod_s = 1e-4\n'
                 '[[specs]]\nname = "lat"\nkind = "latency_p99"\nmax_us = 50\n'
                 '[[specs]]\nname = "miss"\nkind = "missed_per_s"\nmax = 150\n')
    scn = load_scenario(f)
    sig = RunSignals(1e-4)
    lat = np.full(100, 20.0)
    lat[:2] = np.nan  # two missed ticks in 10 ms: 200 per second
    sig.put("latency_us", np.arange(100), lat)
    m = {x.name: x for x in evaluate_all(scn, sig)}
    assert m["lat"].outcome == "PASS" and m["lat"].value == pytest.approx(20.0)
    assert m["miss"].outcome == "FAIL" and m["miss"].value == pytest.approx(200.0)


@pytest.mark.hil
def test_wallclock_hil_loop_runs(tmp_path: Path) -> None:
    """Functional only: inside the VM the timing numbers mean nothing."""
    if not Path("/sys/class/net/vcan0").exists():
        pytest.skip("needs vcan0")
    from hil.wallclock_run import run_scenario_wallclock

    scn = load_scenario(ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml",
                        {"scenario.duration_s": 0.2, "firmware.period_s": 5e-4,
                         "specs": []})
    out = run_scenario_wallclock(scn, tmp_path, channel="vcan0")
    s = json.loads((tmp_path / "summary.json").read_text())
    assert out.error is None, out.error
    w = s["metrics"]["wallclock"]
    assert s["metrics"]["ticks"] == 400 and w["ticks"] == 399
    assert w["missed"] < 400  # some ACTUATIONs arrived in time
    assert (tmp_path / "trace.mcap").exists()
