"""Wall-clock mode: the pacing loop natively, the full HIL loop over vcan (functional)."""

from __future__ import annotations

import gc
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

from hil.scenario import load_scenario
from hil.signals import RunSignals
from hil.specs import evaluate_all
from plant_emulator.wallclock import (
    hybrid_spin_ns,
    pace,
    quietest_cpu,
    realtime_setup,
    rt_throttling,
)

ROOT = Path(__file__).resolve().parents[2]


def test_pacing_never_runs_ahead_of_the_clock() -> None:
    """1 kHz for 2,000 ticks, sleep-then-spin: no tick starts before its boundary, so the
    run lasts at least its ticks' time. How close to the rate it keeps depends on the
    machine's load (rate errors of 1-35 % seen on a shared one for a task that only spins):
    the figures of record are `python -m bench`, not a threshold here."""
    st = pace(2000, 1e-3, spin_ns=hybrid_spin_ns(1e-3, 0.5))
    assert len(st.lateness_ns) == 2000
    assert int(np.min(st.lateness_ns)) >= 0
    # the last tick starts 1,999 periods after the first, at the earliest
    assert st.wall_s >= 1999 * 1e-3 * (1 - 1e-6)


def test_hybrid_spin_leaves_the_sleep_share() -> None:
    assert hybrid_spin_ns(1e-4) == 80_000
    assert hybrid_spin_ns(1 / 18_000, 0.25) == round(1e9 / 18_000 * 0.75)
    with pytest.raises(ValueError, match="sleep_share"):
        hybrid_spin_ns(1e-4, 1.0)


def test_pacing_counts_a_stall_once_and_its_overruns_each() -> None:
    """A 5.5 ms stall at 1 kHz: the ticks whose whole period it covers (51-54) overrun,
    all in one event; the loop catches up and keeps the mean rate; the garbage collector
    is on again after."""
    def work(k: int) -> None:
        if k == 50:
            time.sleep(0.0055)
            assert not gc.isenabled()

    st = pace(300, 1e-3, work, spin_ns=hybrid_spin_ns(1e-3))
    d = st.to_dict()
    assert d["overruns"] >= 4 and 1 <= d["overrun_events"] <= d["overruns"]
    assert st.lateness_ns[51] >= 4_500_000
    assert gc.isenabled()


def test_pacing_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="n_ticks"):
        pace(0, 1e-3)
    with pytest.raises(ValueError, match="period_s"):
        pace(10, float("nan"))


def test_quietest_cpu_counts_device_interrupts_only() -> None:
    text = ("           CPU0       CPU1\n"
            " 36:          0     345048   PCI-MSIX  virtio1-req.0\n"
            " 39:      17617          0   PCI-MSIX  virtio2-output.0\n"
            "LOC:    9999999         10   Local timer interrupts\n")
    if not {0, 1} <= os.sched_getaffinity(0):
        pytest.skip("needs CPUs 0 and 1")
    assert quietest_cpu(text) == 0  # the timer line's 9999999 does not count
    assert quietest_cpu(text.replace("345048", "5")) == 1


def test_rt_throttling_is_reported() -> None:
    text = rt_throttling()
    assert "sched_rt_runtime_us" in text or text == "unknown"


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
