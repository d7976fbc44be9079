"""hil trace check: the specs judged on a stored trace give the run's own verdicts."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.cli import main
from hil.scenario import load_scenario, scenario_table_from_source
from hil.trace.model import open_trace
from hil.trace.rejudge import check
from tests.hil.trace_synth import make_run, write_scenario


@pytest.fixture(scope="module")
def passing(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_run(tmp_path_factory.mktemp("pass"))


@pytest.fixture(scope="module")
def dropped(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # SENSOR frames of three ticks never sent: the drive counts them missing
    return make_run(tmp_path_factory.mktemp("drop"), drop_sensor_ticks=(30, 31, 77))


@pytest.fixture(scope="module")
def failing(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # 2 % off the ideal force and too slow for its settling spec
    return make_run(tmp_path_factory.mktemp("fail"), gain=1.02, max_settle=0.05)


def test_the_attached_base_and_child_source_parses_as_load_scenario_does(tmp_path: Path) -> None:
    scn = load_scenario(write_scenario(tmp_path))
    raw = scenario_table_from_source("x/trace.mcap#step.toml", scn.source, "step.toml")
    assert raw["scenario"]["name"] == "synthetic_step"
    assert raw["firmware"]["mass_rfob_kg"] == 1.0 and raw["firmware"]["period_s"] == 1e-3
    assert "base" not in raw["scenario"] and len(raw["specs"]) == 4


@pytest.mark.parametrize("which", ["passing", "failing", "dropped"])
def test_same_verdicts_and_values_as_the_run(which: str, request: pytest.FixtureRequest) -> None:
    trace = open_trace(request.getfixturevalue(which))
    res = check(trace)
    assert res.differences == []
    assert [m.name for m in res.measurements] == list(res.stored)
    for m in res.measurements:
        row = res.stored[m.name]
        assert (m.outcome, m.value) == (row["outcome"], row["value"])
    outcomes = {m.name: m.outcome for m in res.measurements}
    if which == "failing":
        assert outcomes["steady_state"] == "FAIL" and outcomes["settling"] == "FAIL"
    elif which == "dropped":
        assert outcomes["timing"] == "FAIL"
    else:
        assert set(outcomes.values()) == {"PASS"}


def test_exit_codes(passing: Path, failing: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["trace", "check", str(passing)]) == 0
    assert main(["trace", "check", str(failing)]) == 1
    out = capsys.readouterr().out
    assert "steady_state" in out and "in the run" in out


def test_a_specfile_of_specs_only_judges_the_stored_run(passing: Path, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    spec = tmp_path / "tight.toml"
    spec.write_text('[[specs]]\nname = "tight"\nkind = "steady_state"\nsignal = "force_hat_n"\n'
                    'window_s = [0.15, 0.2]\nexpected = "ideal"\ntolerance_pct = 0.01\n')
    res = check(open_trace(passing), spec)
    assert [(m.name, m.outcome) for m in res.measurements] == [("tight", "FAIL")]
    assert main(["trace", "check", str(passing), str(spec)]) == 1
    bad = tmp_path / "bad.toml"
    bad.write_text('[[specs]]\nname = "x"\nkind = "steady_state"\nsignal = "nope"\n')
    assert main(["trace", "check", str(passing), str(bad)]) == 2
    assert "bad.toml" in capsys.readouterr().err
