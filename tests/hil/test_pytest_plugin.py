"""The pytest plugin's parts that need no CAN: scenarios from Python values, measure()
on synthetic signals, the automatic hil marker."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from hil.errors import ScenarioError
from hil.pytest_plugin import (
    DEFAULT_SCENARIO,
    HilResult,
    HilRig,
    build_scenario,
    build_table,
    scenario_table,
    to_toml,
)
from hil.signals import RunSignals

ROOT = Path(__file__).resolve().parents[2]
pytest_plugins = ["pytester"]


@pytest.fixture
def table() -> dict:
    return scenario_table(ROOT / DEFAULT_SCENARIO)


def test_table_of_a_child_file_has_its_base_merged(table: dict) -> None:
    assert table["scenario"]["name"] == "table1_ktn1.0_mn1.0"
    assert table["plant"]["env_stiffness_n_per_m"] == 400.0  # from base.toml
    assert "base" not in table["scenario"]


def test_force_and_events_make_the_timeline(table: dict, tmp_path: Path) -> None:
    raw = build_table(table, duration_s=0.3, force_cmd_n=0.2, name="mine",
                      events=[{"at_s": 0.15, "kind": "mass", "mass_kg": 1.2}])
    scn = build_scenario(raw, tmp_path / "s.toml")
    assert scn.name == "mine" and scn.duration_s == 0.3 and scn.specs == []
    assert [(e.kind, e.at_s, e.value) for e in scn.events] == [
        ("enable", 0.0, 0.0), ("force", 0.0, 0.2), ("mass", 0.15, 1.2)]
    assert scn.final_force_cmd_n() == 0.2
    # the source the trace gets is a scenario file that reads back to the same table
    # (an empty array of tables has no TOML text)
    assert tomllib.loads(scn.source.decode()) == {k: v for k, v in raw.items() if v != []}


def test_specs_kept_when_the_duration_is_kept(table: dict, tmp_path: Path) -> None:
    scn = build_scenario(build_table(table), tmp_path / "s.toml")
    assert {s.name for s in scn.specs} >= {"steady_state", "settling"}


def test_sets_and_bad_values_are_checked(table: dict, tmp_path: Path) -> None:
    raw = build_table(table, sets={"plant.mass_kg": 0.9})
    assert build_scenario(raw, tmp_path / "s.toml").plant.mass_kg == 0.9
    with pytest.raises(ScenarioError, match=r"plant\.mass_kg"):
        build_scenario(build_table(table, sets={"plant.mass_kg": -1.0}), tmp_path / "s.toml")


def test_to_toml_values() -> None:
    text = to_toml({"scenario": {"name": 'a "q"', "duration_s": 1e-05},
                    "specs": [{"window_s": [0.0, 1.5], "on": True}]})
    assert tomllib.loads(text) == {"scenario": {"name": 'a "q"', "duration_s": 1e-05},
                                   "specs": [{"window_s": [0.0, 1.5], "on": True}]}


def _result(table: dict, tmp_path: Path) -> HilResult:
    raw = build_table(table, duration_s=0.3, force_cmd_n=0.1)
    scn = build_scenario(raw, tmp_path / "s.toml")
    sig = RunSignals(scn.period_s)
    k = np.arange(scn.n_ticks)
    t = k * scn.period_s
    sig.put("force_true_n", k, 0.1 * (1 - np.exp(-t / 0.02)))
    sig.put("force_cmd_n", k, np.full(len(k), 0.1))
    return HilResult(scn, raw, tmp_path, None, sig)


def test_measure_on_synthetic_signals(table: dict, tmp_path: Path) -> None:
    r = _result(table, tmp_path)
    m = r.measure({"name": "ss", "kind": "steady_state", "signal": "force_true_n",
                   "window_s": [0.25, 0.3], "expected": "ideal", "tolerance_pct": 1.0})
    assert m.outcome == "PASS" and m.value == pytest.approx(0.1, rel=1e-3)
    m = r.measure({"name": "settle", "kind": "settling_time", "signal": "force_true_n",
                   "expected": "ideal", "band_pct": 2.0, "max_s": 0.05})
    assert m.outcome == "FAIL" and m.value == pytest.approx(0.02 * np.log(50), abs=2e-3)
    m = r.measure({"name": "none", "kind": "stable", "signal": "force_hat_n"})
    assert m.outcome == "UNSET"
    with pytest.raises(ScenarioError, match="unknown signal"):
        r.measure({"name": "x", "kind": "stable", "signal": "nope"})


def test_rig_paths_relative_to_the_repository(tmp_path: Path) -> None:
    rig = HilRig("vcan0", tmp_path)
    scn = rig.scenario(DEFAULT_SCENARIO, firmware__mass_rfob_kg=1.2)
    assert scn.firmware["mass_rfob_kg"] == 1.2


def test_rig_fixture_tests_get_the_hil_marker(pytester: pytest.Pytester) -> None:
    pytester.makepyfile("""
        def test_uses_rig(hil_rig):
            pass

        def test_plain():
            pass
    """)
    r = pytester.runpytest_subprocess("--collect-only", "-q", "-m", "hil")
    r.stdout.fnmatch_lines(["*test_uses_rig*", "*1/2 tests collected (1 deselected)*"])
