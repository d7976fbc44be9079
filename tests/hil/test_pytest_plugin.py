"""The pytest plugin's parts that need no CAN: scenarios from Python values, measure()
on synthetic signals, the rig's choice (sil, hil, a skip that says why), the hil marker,
scenario paths beside the test file, a SIL run through the fixture."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from hil import paths
from hil.errors import ScenarioError
from hil.pytest_plugin import (
    DEFAULT_SCENARIO,
    HilResult,
    HilRig,
    build_scenario,
    build_table,
    choose_rig,
    scenario_table,
    to_toml,
)
from hil.signals import RunSignals

pytest_plugins = ["pytester"]


@pytest.fixture
def table() -> dict:
    return scenario_table(paths.scenarios_dir() / DEFAULT_SCENARIO)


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


def test_rig_paths_beside_the_test_then_shipped(tmp_path: Path) -> None:
    rig = HilRig("vcan0", tmp_path, root=tmp_path)
    scn = rig.scenario(DEFAULT_SCENARIO, firmware__mass_rfob_kg=1.2)  # a shipped one
    assert scn.firmware["mass_rfob_kg"] == 1.2
    shipped = (paths.scenarios_dir() / DEFAULT_SCENARIO).resolve()
    assert rig.resolve("scenarios" / DEFAULT_SCENARIO).resolve() == shipped
    mine = tmp_path / DEFAULT_SCENARIO.name  # the test's own file wins over a shipped one
    mine.write_text("")
    assert rig.resolve(DEFAULT_SCENARIO.name) == mine
    with pytest.raises(ScenarioError, match=r"nope\.toml: cannot read"):
        rig.scenario("nope.toml")


@pytest.mark.parametrize(("asked", "bus", "mode"), [
    ("auto", True, "hil"), ("auto", False, "sil"), ("sil", True, "sil"),
    ("hil", True, "hil"), ("hil", False, "none")])
def test_rig_choice(monkeypatch: pytest.MonkeyPatch, asked: str, bus: bool, mode: str) -> None:
    import hil.vcan.native as native  # a mock bus: this unit test decides what the host has

    monkeypatch.setattr(native, "can_sockets_available", lambda: True)
    monkeypatch.setattr(native, "interface_is_can", lambda name: bus and name == "vcan3")
    c = choose_rig(asked, "vcan3")
    assert c.mode == mode
    if mode == "none":  # the skip's reason names the channel and the ways out
        assert "'vcan3'" in c.why and "--hil-mode sil" in c.why


def test_rig_choice_rejects_a_bad_ini_mode() -> None:
    with pytest.raises(pytest.UsageError, match="hil_mode = 'fast'"):
        choose_rig("fast", "vcan0")


def test_rig_mode_checked() -> None:
    with pytest.raises(ValueError, match="sil or hil"):
        HilRig("vcan0", Path("."), mode="auto")


RIG_TEST = """
    def test_uses_rig(hil_rig):
        pass

    def test_plain():
        pass
"""


def test_rig_tests_get_the_hil_marker_over_a_bus(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(RIG_TEST)
    r = pytester.runpytest_subprocess("--collect-only", "-q", "-m", "hil", "--hil-mode", "hil")
    r.stdout.fnmatch_lines(["*test_uses_rig*", "*1/2 tests collected (1 deselected)*"])
    r = pytester.runpytest_subprocess("--collect-only", "-q", "-m", "hil", "--hil-mode", "sil")
    r.stdout.fnmatch_lines(["*no tests collected (2 deselected)*"])


def test_hil_asked_without_the_bus_skips_with_the_reason(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(RIG_TEST)
    pytester.makeini("[pytest]\nhil_mode = hil\nhil_channel = nosuch9\n")
    r = pytester.runpytest_subprocess("-rs")
    r.stdout.fnmatch_lines(["forcehil rig: none (--hil-mode hil: *nosuch9*",
                            "SKIPPED*--hil-mode hil: *nosuch9*--hil-mode sil*"])
    r.assert_outcomes(passed=1, skipped=1)


def test_a_sil_run_through_the_fixture_with_a_scenario_beside_the_test(
        pytester: pytest.Pytester) -> None:
    table = build_table(scenario_table(paths.scenarios_dir() / DEFAULT_SCENARIO), name="mine")
    pytester.path.joinpath("mine.toml").write_text(to_toml(table))  # no base: stands alone
    pytester.makepyfile(test_sil="""
        def test_step(hil_rig, hil_mode):
            assert hil_mode == "sil"
            scn = hil_rig.scenario("mine.toml")
            assert scn.name == "mine"
            r = hil_rig.run(0.05, force_cmd_n=0.1)
            assert r.error is None, r.error
            assert r.trace_path.is_file()
            f = r.signals.get("force_true_n")
            assert len(f.t_s) == 500 and f.values[-1] > 0.01  # it pushed
    """)
    r = pytester.runpytest_subprocess("--hil-mode", "sil", "-p", "no:cacheprovider")
    r.assert_outcomes(passed=1)
