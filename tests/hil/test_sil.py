"""Software-in-the-loop: the C core in process against the same plant, specs and trace."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hil import predictions, sil
from hil.cli import main as hil_main
from hil.errors import ScenarioError
from hil.scenario import load_scenario
from plant_emulator.physics import Plant

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "scenarios" / "paper" / "table1"


@pytest.mark.parametrize("name", ["ktn1.0_mn0.8", "ktn1.0_mn1.2", "ktn0.8_mn1.0"])
def test_sil_matches_sampled_prediction(name: str, tmp_path: Path) -> None:
    """Within 0.1 % of the sampled-data model on settling time and overshoot."""
    scn = load_scenario(TABLE1 / f"{name}.toml")
    pred = predictions.prepare(scn, tmp_path, force=True)
    assert pred is not None
    out = sil.run_sil(scn, tmp_path / "run", trace=False, prediction=pred).outcome
    m = {x.name: x for x in out.measurements}
    assert out.verdict == "PASS", [(x.name, x.outcome, x.detail) for x in out.measurements]
    for key, pk in (("settling", "settling_time_s"), ("overshoot", "overshoot_pct")):
        v = m[key].value
        assert v is not None
        assert abs(v - pred[pk]) <= 1e-3 * abs(pred[pk]), (key, v, pred[pk])


def test_sil_trace_verifies(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scn_file = TABLE1 / "ktn1.0_mn1.0.toml"
    code = hil_main(["run", str(scn_file), "--out", str(tmp_path), "--mode", "sil"])
    assert code == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["mode"] == "sil" and summary["metrics"]["ticks"] == 20000
    assert hil_main(["trace", "verify", str(tmp_path / "trace.mcap")]) == 0
    assert "OK" in capsys.readouterr().out


def test_sil_plant_in_c_equals_python_plant() -> None:
    """The C block stepping gives the Python plant's numbers bit for bit (same sums)."""
    scn = load_scenario(TABLE1 / "ktn1.0_mn0.8.toml")
    res = sil.simulate(scn)
    plant = Plant(scn.plant_params(), scn.period_s)
    pos = []
    for k in range(res.n_ticks):
        plant.step(res.cols[sil.IREF, k])
        pos.append(plant.state.pos_m)
    assert np.array_equal(np.asarray(pos), res.cols[sil.POS])


def test_sil_contact_mode_switch_goes_through_python_plant() -> None:
    """Start off the object: the first contact is located by the exact Python plant."""
    scn = load_scenario(TABLE1 / "ktn1.0_mn1.0.toml",
                        {"plant.initial_pos_m": -1e-4})
    res = sil.simulate(scn)
    assert res.python_steps >= 1
    assert res.error is None and np.all(np.isfinite(res.cols[sil.FTRUE]))
    assert res.cols[sil.FTRUE][-1] > 0.05


def test_sil_refuses_bad_parameters() -> None:
    scn = load_scenario(TABLE1 / "ktn1.0_mn1.0.toml")
    fw = dict(scn.firmware, g_dob_rad_per_s=1e6)
    with pytest.raises(Exception, match="g_dob"):
        sil.SilCore(fw)


def test_sil_sweep_on_two_workers(tmp_path: Path) -> None:
    from hil.sil_sweep import run_sweep_sil
    from hil.sweep import load_sweep

    sd = load_sweep(ROOT / "scenarios" / "sweeps" / "table1_mass_mc.toml")
    sd.cases = sd.cases[:6]
    summary = run_sweep_sil(sd, tmp_path, 2)
    assert summary["cases"] == 6 and summary["passed"] == 6, summary["matrix"]
    assert json.loads((tmp_path / "sweep.json").read_text())["mode"] == "sil"


def test_sil_sweep_writes_traces_only_for_failing_cases(tmp_path: Path) -> None:
    """traces="failed": a trace.mcap for each case that did not pass, none for the rest;
    the rows say how long the workers computed and waited for a CPU."""
    from hil.sil_sweep import run_sweep_sil
    from hil.sweep import load_sweep

    base = (TABLE1 / "base.toml").as_posix()
    f = tmp_path / "mc.toml"
    f.write_text(f'[scenario]\nbase = "{base}"\nname = "mc"\nduration_s = 0.3\n'
                 '[[specs]]\nname = "overshoot"\nkind = "overshoot"\nsignal = "force_true_n"\n'
                 'expected = "ideal"\nmax_pct = 1.0\n'  # Table 1 overshoots ~47 %: fails
                 '[sweep]\nkind = "grid"\n[[sweep.params]]\nkey = "firmware.mass_rfob_kg"\n'
                 'values = [0.8, 1.0]\n')
    sd = load_sweep(f)
    out = tmp_path / "out"
    summary = run_sweep_sil(sd, out, 2, traces="failed")
    assert summary["failed"] == 2, summary["matrix"]
    for c in sd.cases:
        assert (out / c.name / "trace.mcap").stat().st_size > 0
        assert json.loads((out / c.name / "summary.json").read_text())["mode"] == "sil"
    assert summary["worker_cpu_s"] > 0 and summary["worker_runqueue_wait_s"] >= 0

    ok = tmp_path / "ok.toml"
    ok.write_text(f.read_text().replace("max_pct = 1.0", "max_pct = 90.0"))
    out2 = tmp_path / "out2"
    s2 = run_sweep_sil(load_sweep(ok), out2, 1, traces="failed")
    assert s2["passed"] == 2 and not list(out2.glob("*/trace.mcap"))
    with pytest.raises(ValueError, match="traces"):
        run_sweep_sil(load_sweep(ok), out2, 1, traces="some")


def test_sil_stroke_end_is_the_python_plants_hard_stop() -> None:
    """A stroke end inside the run: the tick goes to the Python plant (clamp, velocity
    lost), bit for bit as lockstep's plant, with its stroke_end events and hit count."""
    scn = load_scenario(TABLE1 / "ktn1.0_mn0.8.toml", {"plant.stroke_max_m": 1e-4})
    res = sil.simulate(scn)
    plant = Plant(scn.plant_params(), scn.period_s)
    pos, hits = [], []
    for k in range(res.n_ticks):
        plant.step(res.cols[sil.IREF, k])
        pos.append(plant.state.pos_m)
        if plant.stroke_hit:
            hits.append(k)
            plant.stroke_hit = ""
    assert np.array_equal(np.asarray(pos), res.cols[sil.POS])
    assert hits and float(np.max(res.cols[sil.POS])) == 1e-4
    assert res.plant is not None and res.plant.stroke_hits == len(hits)
    assert [k for k, kind, _ in res.fired if kind == "stroke_end"] == hits


def test_sil_end_event_stops_the_run(tmp_path: Path) -> None:
    """As in lockstep: an end event stops the run before its tick."""
    f = tmp_path / "end.toml"
    f.write_text(f'[scenario]\nbase = "{(TABLE1 / "base.toml").as_posix()}"\nname = "e"\n'
                 '[[events]]\nat_s = 0.0\nkind = "enable"\n'
                 '[[events]]\nat_s = 0.0\nkind = "force"\nforce_cmd_n = 0.1\n'
                 '[[events]]\nwhen = "force_true_n > 0.05"\nkind = "end"\n[[specs]]\n'
                 'name = "s"\nkind = "stable"\nsignal = "force_true_n"\n')
    scn = load_scenario(f)
    res = sil.simulate(scn)
    first = int(np.argmax(res.cols[sil.FTRUE] > 0.05))
    assert res.ended and 0 < first < res.n_ticks <= first + 2
    s = sil.run_sil(scn, tmp_path / "run", trace=False).outcome.summary
    assert s["metrics"]["ticks"] == res.n_ticks < s["metrics"]["ticks_planned"]


def test_sil_refuses_bus_faults(tmp_path: Path) -> None:
    f = tmp_path / "drop.toml"
    f.write_text(f'[scenario]\nbase = "{(TABLE1 / "base.toml").as_posix()}"\nname = "d"\n'
                 '[[events]]\nat_s = 0.0\nkind = "enable"\n'
                 '[[events]]\nat_s = 0.01\nkind = "drop"\nmessage = "SENSOR"\n'
                 'duration_s = 0.001\n')
    with pytest.raises(ScenarioError, match=r"bus faults .*drop"):
        sil.simulate(load_scenario(f))


def test_sil_drive_state_column() -> None:
    """The drive state each ACTUATION carried (the trace's drive_state): IDLE until the
    enable, ENABLED after."""
    scn = load_scenario(TABLE1 / "ktn1.0_mn1.0.toml", {
        "scenario.duration_s": 0.05, "specs": [],
        "events": [{"at_s": 0.01, "kind": "enable"},
                   {"at_s": 0.0, "kind": "force", "force_cmd_n": 0.1}]})
    res = sil.simulate(scn)
    k_on = round(0.01 / scn.period_s)
    st = res.record().drive_state
    assert set(st[:k_on].tolist()) == {sil.IDLE}  # type: ignore[attr-defined]
    assert set(st[k_on:].tolist()) == {sil.ENABLED}  # type: ignore[attr-defined]


def test_sil_sweep_cli_traces_all(tmp_path: Path) -> None:
    f = tmp_path / "g.toml"
    f.write_text(f'[scenario]\nbase = "{(TABLE1 / "base.toml").as_posix()}"\nname = "g"\n'
                 'duration_s = 0.2\n[[specs]]\nname = "s"\nkind = "stable"\n'
                 'signal = "force_true_n"\n[sweep]\nkind = "grid"\n[[sweep.params]]\n'
                 'key = "firmware.mass_rfob_kg"\nvalues = [0.9, 1.1]\n')
    out = tmp_path / "out"
    hil_main(["sweep", str(f), "--mode", "sil", "--out", str(out), "--parallel", "1",
              "--traces", "all"])
    assert sorted(p.parent.name for p in out.glob("*/trace.mcap")) == ["case_0000",
                                                                        "case_0001"]
