"""hil design: the vectorized model against hil.analysis, the design files' checks, the
done-when checks of issue 17 (Table 2: no worse than the paper's rule on worst-case phase
margin and settling; Table 1: the stability boundary in Mn_rfob within 0.1 % of the exact
one), the files it writes, and the SIL Monte Carlo of --verify."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hil.analysis import (
    SAMPLED,
    closed_loop,
    loop_margins,
    open_loop,
    paper,
    step_metrics,
    step_response,
)
from hil.analysis.model import ModelParams
from hil.analysis.response import predict_model, stability_crossings
from hil.design import batch as bt
from hil.design import method
from hil.design.output import summary_dict, write_files
from hil.design.spec import load_design, parse_design
from hil.errors import ScenarioError
from hil.scenario import load_scenario
from hil.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[2]
DESIGNS = ROOT / "scenarios" / "design"
TABLE1 = ROOT / "scenarios" / "paper" / "table1"


def _cases() -> list[ModelParams]:
    t1 = ModelParams.from_scenario(load_scenario(TABLE1 / "ktn1.2_mn0.8.toml"))
    return [t1, t1.with_(mass_dob=1.3, kt_dob=13.0, stiffness_n_per_m=2500.0, mass_kg=0.7),
            paper.table2_params(0.94, False)]


@pytest.mark.parametrize("lead", [False, True])
@pytest.mark.parametrize("case", [1, 2])
def test_batch_model_is_hil_analysis_sampled_model(lead: bool, case: int) -> None:
    """Poles, L1-L3 margins, F_res/F_cmd and the step figures of the vectorized model are
    those of hil.analysis.model's interconnection for the same parameters."""
    p0 = _cases()[case]
    ps = [p0.with_(lead_gain=1.8, lead_corner=40.0) if lead else p0.with_(lead_gain=None,
                                                                         lead_corner=None)]
    ps.append(ps[0].with_(mass_rfob=0.9 * ps[0].mass_rfob, cf=1.2 * ps[0].cf))
    b = bt.Batch.of(ps)
    z = bt.poles(b)
    w = bt.frequency_grid(b.ts)
    r = bt.responses(b, w)
    t, y = bt.step_responses(b, 1.0, 1)
    st, ov = bt.step_figures(t, y, b.kt_n_per_a / b.kt_rfob)
    for i, p in enumerate(ps):
        ref = np.sort_complex(np.asarray(closed_loop(p, SAMPLED).poles()))
        np.testing.assert_allclose(np.sort_complex(z[i]), ref, atol=5e-6)
        from hil.analysis.metrics import evaluate

        tf = evaluate(closed_loop(p, SAMPLED)[0, 0], w[::100])
        np.testing.assert_allclose(r["T"][i, ::100], tf, rtol=1e-5)
        for loop in ("L1", "L2", "L3"):
            lm = loop_margins(open_loop(p, SAMPLED, loop))
            pm, _ = bt.phase_margins(r[loop][i:i + 1], w)
            if math.isfinite(lm.phase_margin_deg):
                assert pm[0] == pytest.approx(lm.phase_margin_deg, abs=0.05), loop
            else:
                assert not math.isfinite(pm[0]), loop
        tt, yy = step_response(p, 1.0)
        m = step_metrics(tt, yy, p.ideal_force_gain * p.force_cmd_n)
        np.testing.assert_allclose(y[i] * p.force_cmd_n, yy, rtol=0,
                                   atol=1e-9 * p.force_cmd_n)
        if m.settling_time_s is None:
            assert st[i] == math.inf
        else:
            assert st[i] == pytest.approx(m.settling_time_s, abs=1e-9)
        assert ov[i] == pytest.approx(m.overshoot_pct, rel=1e-6, abs=1e-9)


def _spec(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "d.toml"
    f.write_text(text)
    return f


GOOD = (DESIGNS / "table2.toml").read_text()


@pytest.mark.parametrize("old,new,key,words", [
    ("mass_rfob_kg = [0.3, 1.0]", "mass_rfob_kg = [1.0, 0.3]", "firmware.mass_rfob_kg",
     "low must be below high"),
    ("lead_gain = [1.0, 3.0]", "lead_gain = [1.0, 300.0]", "firmware.lead_gain",
     "out of range"),
    ("kt_n_per_a = 4.3", "kt_n_per_a = -4.3", "plant.kt_n_per_a", "> 0"),
    ("[requirement]", "[requirement]\nbandwidth = 3", "requirement.bandwidth", "unknown key"),
    ('objective = "settling"', 'objective = "speed"', "design.objective", "must be one of"),
    ("period_s = 5.56e-5", "period_s = [5e-5, 6e-5]", "firmware.period_s", "not designed"),
    ("g_dob_rad_per_s = 1500.0", "g_dob_rad_per_s = 30000.0", "firmware.g_dob_rad_per_s",
     "drive's limit"),
    ('loops = ["L1"]', 'loops = ["L4"]', "requirement.loops", "L1, L2, L3"),
    ("settling_s = 0.355", "settling_s = 3.0", "requirement.settling_s", "horizon_s"),
    ("amp_bandwidth_hz = 5000.0\n", "", "plant.amp_bandwidth_hz", "missing value"),
    ("nominal_mass_kg = 0.8", "nominal_mass_kg = 1.5", "design.nominal_mass_kg",
     "outside plant.virtual_mass_kg"),
])
def test_bad_design_files_name_the_file_and_key(tmp_path: Path, old: str, new: str, key: str,
                                               words: str) -> None:
    assert old in GOOD
    f = _spec(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ScenarioError) as e:
        load_design(f)
    assert e.value.key == key and words in e.value.problem, str(e.value)
    assert str(f) in str(e.value)


def test_nothing_free_is_an_error(tmp_path: Path) -> None:
    import tomllib

    raw = tomllib.loads(GOOD)
    for k in ("mass_dob_kg", "mass_rfob_kg", "lead_gain", "lead_corner_rad_per_s"):
        raw["firmware"][k] = 1.0 if k != "lead_corner_rad_per_s" else 30.0
    with pytest.raises(ScenarioError, match="nothing to design"):
        parse_design(tmp_path / "x.toml", raw)


# -- done when: Table 2 ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def table2(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    spec = load_design(DESIGNS / "table2.toml")
    res = method.optimize(spec)
    out = tmp_path_factory.mktemp("design_table2")
    files = write_files(spec, res, out)
    return spec, res, files


def test_table2_design_is_no_worse_than_the_papers_rule(table2: tuple,
                                                        record_property) -> None:
    _, res, _ = table2
    d, b = res.worst, res.baseline_worst
    for k, v in (("design_pm", d.pm_deg), ("paper_pm", b.pm_deg),
                 ("design_settling", d.settling_s), ("paper_settling", b.settling_s)):
        record_property(k, v)
    assert res.feasible, res.violations
    assert d.pm_deg >= b.pm_deg
    assert d.settling_s <= b.settling_s
    # the paper's rule is the paper's Table 2 runs: its worst cases are the experiment's
    # Mv = 0.94 (least phase margin) and Mv = 0.70 (slowest), as hil.analysis computes them
    assert b.at["phase_margin"]["virtual_mass_kg"] == pytest.approx(0.94)
    p94 = paper.table2_params(0.94, True)
    assert b.pm_deg == pytest.approx(loop_margins(open_loop(p94, SAMPLED, "L1"))
                                     .phase_margin_deg, abs=0.05)
    assert b.settling_s == pytest.approx(
        predict_model(paper.table2_params(0.70, True), SAMPLED, True, 2.0).settling_time_s,
        abs=2e-3)


def test_table2_worst_case_confirmed_by_hil_analysis(table2: tuple) -> None:
    """The design's worst cases, recomputed tick by tick by hil.analysis (python-control)."""
    spec, res, _ = table2
    for key in ("phase_margin", "settling"):
        mv = res.worst.at[key]["virtual_mass_kg"]
        s = mv / spec.nominal_mass_kg
        p = paper.table2_params(0.8, True).with_(
            mass_dob=res.design["mass_dob_kg"] * s, mass_rfob=res.design["mass_rfob_kg"] * s,
            lead_gain=res.design["lead_gain"], lead_corner=res.design["lead_corner_rad_per_s"])
        m = predict_model(p, SAMPLED, True, 2.0)
        if key == "phase_margin":
            assert m.margins["L1"].phase_margin_deg == pytest.approx(res.worst.pm_deg, abs=0.05)
        else:
            assert m.settling_time_s == pytest.approx(res.worst.settling_s, abs=2e-3)
        assert m.settling_time_s <= res.worst.settling_s + 2e-3
        assert m.margins["L1"].phase_margin_deg >= res.worst.pm_deg - 0.05


def test_table2_files_validate_and_follow_the_virtual_mass(table2: tuple) -> None:
    spec, res, files = table2
    text = files["params"].read_text()
    got = dict(line.split("#")[0].split("=") for line in text.splitlines()
               if "=" in line and not line.startswith("#"))
    got = {k.strip(): float(v) for k, v in got.items()}
    assert got["mass_rfob_kg"] == pytest.approx(res.design["mass_rfob_kg"], rel=1e-6)
    assert got["lead_enabled"] == 1
    scn = load_scenario(files["scenario"])
    assert scn.firmware["lead_gain"] == pytest.approx(res.design["lead_gain"], rel=1e-6)
    sd = load_sweep(files["sweep"])
    assert len(sd.cases) == spec.mc_cases >= 1000
    mv = [c.values["firmware.mass_dob_kg"] / res.design["mass_dob_kg"] * 0.8 for c in sd.cases]
    assert 0.70 <= min(mv) < 0.71 and 0.93 < max(mv) <= 0.94
    for c in sd.cases[:20]:  # Mn_rfob / Mn_dob is the design's in every case
        assert c.values["firmware.mass_rfob_kg"] / c.values["firmware.mass_dob_kg"] == \
            pytest.approx(res.design["mass_rfob_kg"] / res.design["mass_dob_kg"])
    suite = files["worst_suite"].parent
    worst = sorted(suite.glob("*_worst_*.toml"))
    assert worst
    for f in worst:
        load_scenario(f)


# -- done when: Table 1 --------------------------------------------------------------------

def test_table1_boundary_is_the_exact_one_within_0p1_pct() -> None:
    spec = load_design(DESIGNS / "table1.toml")
    res = method.optimize(spec, n_designs=16, starts=1, maxfev=20, rounds=1)
    s = summary_dict(spec, res)
    p = ModelParams.from_scenario(load_scenario(TABLE1 / "ktn1.0_mn1.0.toml"))
    exact = stability_crossings(p, SAMPLED, True, 3 * p.eq13_mass_rfob_limit)[0]
    got = s["boundary"]["exact_kg"]
    assert abs(got - exact) / exact < 1e-3, (got, exact)
    assert s["boundary"]["eq13_kg"] == pytest.approx(p.eq13_mass_rfob_limit)
    # necessary, not sufficient: the exact boundary lies below eq. (13)
    assert got < s["boundary"]["eq13_kg"]
    # just below it stable, just above it not (the reference model's poles)
    for f, stable in ((0.999, True), (1.001, False)):
        z = np.asarray(closed_loop(p.with_(mass_rfob=got * f), SAMPLED).poles())
        assert (np.max(np.abs(z)) < 1) == stable


def test_infeasible_requirement_names_the_part_that_fails_first(tmp_path: Path) -> None:
    f = _spec(tmp_path, (DESIGNS / "table1.toml").read_text()
              .replace("phase_margin_deg = 30.0", "phase_margin_deg = 89.0"))
    spec = load_design(f)
    res = method.optimize(spec, n_designs=16, starts=1, maxfev=20, rounds=1)
    assert not res.feasible
    ff = res.first_failure
    assert ff is not None and ff["part"] == "phase_margin_deg"
    assert ff["required"] == 89.0
    assert ff["optimized_design_shortfall"] == pytest.approx(89.0 - res.worst.pm_deg)
    # the shortfall is the best margin reached over the free parameter (Mn_rfob, 1-D
    # here): no value of it does more than a degree better than reported
    us = np.linspace(0.0, 1.0, 41)
    ws = method.evaluate_designs(spec, [method._free_vector(spec, np.array([u])) for u in us],
                                 method.range_sample(spec, 0), method.range_names(spec))
    best = max(w.pm_deg for w in ws)
    assert 0 < ff["shortfall"] <= 89.0 - best + 1.0
    assert 89.0 - best <= ff["shortfall"] + 1.0


def test_cli_design_report_and_verify_in_sil(tmp_path: Path, capsys) -> None:
    """The whole command on the Table 2 file: report, figures, and a 1,000-case SIL Monte
    Carlo whose every case is the model's prediction within the paper suites' 3 %."""
    from hil.cli import main

    rc = main(["design", str(DESIGNS / "table2.toml"), "--out", str(tmp_path), "--verify"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "paper's rule" in out and "stability boundary in Mn_rfob" in out
    d = json.loads((tmp_path / "design.json").read_text())
    v = d["verify_sil"]
    assert v["cases"] >= 1000 and v["failed"] == 0 and v["errors"] == 0
    assert v["settling_within_tolerance"] == v["cases"]
    assert v["overshoot_within_tolerance"] == v["cases"]
    assert v["worst_measured_settling_s"] <= d["design_worst"]["settling_s"] + 2e-3
    for png in ("stability_map.png", "margins.png", "envelopes.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    assert "stability_map.png" in (tmp_path / "report.html").read_text()


def test_cli_design_bad_file_exits_2(tmp_path: Path, capsys) -> None:
    from hil.cli import main

    f = _spec(tmp_path, GOOD.replace("force_gain_per_kg = 2.5", "force_gain_per_kg = 'a'"))
    assert main(["design", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and "firmware.force_gain_per_kg" in err


def test_committed_table2_worst_cases_are_current(table2: tuple) -> None:
    """scenarios/design/table2_worst/ (the HIL test's runs) is what `hil design` writes now:
    regenerate with `hil design scenarios/design/table2.toml --out DIR` and copy DIR/worst."""
    _, _, files = table2
    fresh_dir = files["worst_suite"].parent
    committed = DESIGNS / "table2_worst"
    fresh = sorted(p.name for p in fresh_dir.glob("*.toml"))
    assert fresh == sorted(p.name for p in committed.glob("*.toml"))
    for name in fresh:
        if name == "suite.toml":
            continue
        a, b = load_scenario(committed / name), load_scenario(fresh_dir / name)
        assert a.duration_s == b.duration_s, name
        assert vars(a.plant) == pytest.approx(vars(b.plant), rel=1e-9), name
        assert a.firmware == pytest.approx(b.firmware, rel=1e-4), name
        assert [s.name for s in a.specs] == [s.name for s in b.specs], name
        for sa, sb in zip(a.specs, b.specs, strict=True):
            assert sa.params.keys() == sb.params.keys(), (name, sa.name)
            for k, v in sa.params.items():
                if isinstance(v, float):
                    assert v == pytest.approx(sb.params[k], rel=1e-3), (name, sa.name, k)
                else:
                    assert v == sb.params[k], (name, sa.name, k)


def test_sweep_param_follows_another(tmp_path: Path) -> None:
    """The sweep files of a virtual-mass design move Mn_rfob with Mn_dob (hil/sweep.py)."""
    base = (ROOT / "scenarios" / "sweeps" / "table2_mass_mc.toml").read_text()
    head = base[:base.index("[sweep]")]
    text = head + ('[sweep]\nkind = "monte_carlo"\ncases = 5\nseed = 3\n\n[[sweep.params]]\n'
                   'key = "firmware.mass_dob_kg"\nlow = 0.7\nhigh = 0.94\n\n[[sweep.params]]\n'
                   'key = "firmware.mass_rfob_kg"\nfollows = "firmware.mass_dob_kg"\n'
                   "ratio = 0.85\n")
    f = tmp_path / "s.toml"
    f.write_text(text.replace('base = "../paper/table2/base.toml"', 'base = "'
                              + str(ROOT / "scenarios/paper/table2/base.toml") + '"'))
    sd = load_sweep(f)
    for c in sd.cases:
        assert 0.7 <= c.values["firmware.mass_dob_kg"] <= 0.94
        assert c.values["firmware.mass_rfob_kg"] == pytest.approx(
            0.85 * c.values["firmware.mass_dob_kg"])
        assert load_scenario(f, c.values).firmware["mass_rfob_kg"] == pytest.approx(
            c.values["firmware.mass_rfob_kg"])
    f.write_text(f.read_text().replace('follows = "firmware.mass_dob_kg"',
                                       'follows = "plant.mass_kg"'))
    with pytest.raises(ScenarioError, match="which no other"):
        load_sweep(f)
