"""hil.analysis: the interconnected models against the paper's closed forms, the firmware's
discrete law run tick by tick, and the HIL-equivalent Table 1 references."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hil.analysis import (
    CONTINUOUS,
    SAMPLED,
    ModelParams,
    closed_loop,
    loop_margins,
    mass_boundary,
    open_loop,
    paper,
    predict,
    step_response,
)
from hil.analysis.metrics import evaluate
from hil.analysis.model import _wire, blocks, lead_z, q_accel_z, q_lowpass_z
from hil.scenario import load_scenario
from plant_emulator.physics import Plant

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "scenarios" / "paper" / "table1"
NAMES = ["ktn1.0_mn1.0", "ktn1.0_mn0.8", "ktn1.0_mn1.2", "ktn0.8_mn1.0", "ktn1.2_mn1.0"]
# HIL-equivalent references (double-precision firmware law with the exact plant):
# 2 % settling time of the ideal force, overshoot
REFERENCES = {
    "ktn1.0_mn1.0": (0.4293, 44.02),
    "ktn1.0_mn0.8": (0.6194, 47.18),
    "ktn1.0_mn1.2": (0.3449, 40.37),
    "ktn0.8_mn1.0": (0.397, 43.19),
    "ktn1.2_mn1.0": (0.5405, 44.68),
}
W = np.logspace(-0.5, 4.5, 60)


def table1(name: str) -> ModelParams:
    return ModelParams.from_scenario(load_scenario(TABLE1 / f"{name}.toml"))


def variants() -> list[ModelParams]:
    """Table 1 cases plus ones the paper's derivation must also cover: DOB mismatch
    (alpha != 1), the lead of eq. (21), a stiffer object."""
    base = table1("ktn1.0_mn1.0")
    return [*(table1(n) for n in NAMES),
            base.with_(mass_dob=1.3, kt_dob=13.0, kt_rfob=16.0, mass_rfob=0.7),
            base.with_(lead_gain=1.25, lead_corner=30.14, mass_rfob=0.85),
            base.with_(stiffness_n_per_m=2500.0, mass_kg=0.8)]


def close(a: np.ndarray, b: np.ndarray, rtol: float) -> float:
    err = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))
    assert err < rtol, f"relative error {err:.3g}"
    return err


# -- discrete filters: what the firmware computes ---------------------------------------

def test_filters_are_the_tustin_images_the_firmware_uses():
    import control as ct

    from tests.plant_emulator.mock_drive import _Biquad

    ts, g = 1e-4, 1500.0
    for (b, a), cont, mock in (
            (q_lowpass_z(g, ts), ct.tf([g * g], [1, 2 * g, g * g]), ((0, 0, g * g))),
            (q_accel_z(g, ts), ct.tf([g * g, 0, 0], [1, 2 * g, g * g]), ((g * g, 0, 0)))):
        d = ct.c2d(cont, ts, method="tustin")
        np.testing.assert_allclose(b, d.num[0][0], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(a, d.den[0][0], rtol=1e-10)
        bq = _Biquad(mock, (1, 2 * g, g * g), ts)
        np.testing.assert_allclose(b, bq.b, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(a, bq.a, rtol=1e-10)
    bl, al = lead_z(1.25, 30.14, ts)
    dl = ct.c2d(ct.tf([1.25, 30.14], [1, 30.14]), ts, method="tustin")
    np.testing.assert_allclose(bl, dl.num[0][0], rtol=1e-10)
    np.testing.assert_allclose(al, dl.den[0][0], rtol=1e-10)
    assert q_lowpass_z(g, ts)[0].sum() == pytest.approx(q_lowpass_z(g, ts)[1].sum(), rel=1e-15)


# -- the paper's closed forms --------------------------------------------------------------

def _two_dof(p: ModelParams) -> tuple[np.ndarray, np.ndarray]:
    """With F_hat cut at the controller: x/u and F_hat/x, u = F_cmd - F_hat."""
    sys = _wire(blocks(p, CONTINUOUS, amp=False), {"ctrl": ("F_hat", "F_hat_in")},
                ["F_hat_in"], ["x", "F_hat"])
    x = evaluate(sys[0, 0], W)
    fh = evaluate(sys[1, 0], W)
    return -x, fh / x


@pytest.mark.parametrize("i", range(8))
def test_eq1_and_eq5_match_the_interconnection(i):
    p = variants()[i]
    x_u, fh_x = _two_dof(p)
    close(x_u, paper.eq1_x_over_u(p, 1j * W), 1e-7)
    close(fh_x, paper.eq5_feedback(p, 1j * W), 1e-7)


def test_eq4_is_eq1_within_the_dob_bandwidth():
    # DOB mass 30 % off (alpha = 1.3): within the DOB's bandwidth the motor is still the
    # mass 1/Cf; beyond it the mismatch shows (x/u -> alpha Cf / s^2)
    p = table1("ktn1.0_mn1.0").with_(mass_dob=1.3)
    w = np.logspace(np.log10(20), np.log10(80), 20)
    close(paper.eq1_x_over_u(p, 1j * w), paper.eq4_x_over_u(p, 1j * w), 0.035)
    ratio = paper.eq1_x_over_u(p, 3e4j) / paper.eq4_x_over_u(p, 3e4j)
    assert abs(ratio - p.alpha) < 0.01


@pytest.mark.parametrize("i", range(8))
def test_eq11_eq12_total_transfer_function(i):
    p = variants()[i]
    cl = closed_loop(p, CONTINUOUS, amp=False)
    s = 1j * W
    close(evaluate(cl[1, 0], W), 1.0 / paper.eq12_dxf(p, s), 1e-7)      # x / F_cmd, eq. 11
    close(evaluate(cl[0, 0], W), paper.fres_over_fcmd(p, s), 1e-7)      # F_res / F_cmd


@pytest.mark.parametrize("i", range(8))
def test_loop_transfer_functions_eq14_eq17_eq19(i):
    p = variants()[i]
    s = 1j * W
    l1 = evaluate(open_loop(p, CONTINUOUS, "L1", amp=False), W)
    close(l1, paper.eq14_l1(p, s), 1e-7)
    close(paper.eq14_l1_product(p, s), paper.eq14_l1(p, s), 1e-9)  # eq. (14) two ways
    close(evaluate(open_loop(p, CONTINUOUS, "L2", amp=False), W), paper.eq17_l2(p, s), 1e-7)
    close(evaluate(open_loop(p, CONTINUOUS, "L3", amp=False), W), paper.eq19_l3(p, s), 1e-7)
    # every breaking closes the same loop: 1 + L_i = D_xf / D_i vanishes at its poles
    poles = np.asarray(closed_loop(p, CONTINUOUS, amp=False).poles())
    dom = poles[np.argmax(poles.real)]
    for loop in ("L1", "L2", "L3"):
        ol = open_loop(p, CONTINUOUS, loop, amp=False)
        assert abs(1 + complex(ol(dom))) < 1e-6, loop


def test_margins_of_a_known_loop():
    import control as ct

    sys = ct.ss(ct.tf([1.0], [1.0, 1.0, 0.0]))      # 1 / (s (s + 1))
    m = loop_margins(sys, np.logspace(-2, 2, 2000))
    wc = math.sqrt((math.sqrt(5) - 1) / 2)
    assert m.gain_crossover_rad_s == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(wc)), rel=1e-9)
    assert m.gain_margin == math.inf
    sys3 = ct.ss(ct.tf([2.0], [1.0, 3.0, 3.0, 1.0]))  # 2/(s+1)^3: gm = 4 at sqrt(3)
    m3 = loop_margins(sys3, np.logspace(-2, 2, 2000))
    assert m3.gain_margin == pytest.approx(4.0, rel=1e-9)
    assert m3.phase_crossover_rad_s == pytest.approx(math.sqrt(3), rel=1e-9)


# -- steady state and the stability boundary ----------------------------------------------

@pytest.mark.parametrize("i", range(8))
def test_steady_state_is_kt_over_ktn_rfob(i):
    p = variants()[i]
    for kind in (CONTINUOUS, SAMPLED):
        dc = float(closed_loop(p, kind)[0, 0].dcgain())
        assert dc == pytest.approx(p.kt_n_per_a / p.kt_rfob, rel=1e-9), kind


def test_eq13_against_the_exact_boundary(record_property):
    p = table1("ktn1.0_mn1.0")
    mb = mass_boundary(p)
    eq13 = 1 / p.cf + p.kt_rfob / p.kt_n_per_a * p.mass_kg
    assert mb["eq13_limit"] == pytest.approx(eq13)
    for key, kind, amp in (("continuous", CONTINUOUS, False),
                           ("continuous_amp", CONTINUOUS, True), ("sampled", SAMPLED, True)):
        up = mb[f"upper_{key}"]
        record_property(f"gap_{key}_pct", mb[f"gap_{key}_pct"])
        # eq. (13) is one Routh-Hurwitz condition: necessary, not sufficient
        assert up < eq13, key
        assert mb[f"gap_{key}_pct"] > -10, key
        below = closed_loop(p.with_(mass_rfob=up * (1 - 1e-4)), kind, amp).poles()
        above = closed_loop(p.with_(mass_rfob=up * (1 + 1e-4)), kind, amp).poles()
        if kind == SAMPLED:
            assert np.max(np.abs(below)) < 1 < np.max(np.abs(above))
        else:
            assert np.max(below.real) < 0 < np.max(above.real)
    # the amplifier lag and the sampling only take margin away
    assert mb["upper_sampled"] <= mb["upper_continuous_amp"] <= mb["upper_continuous"]


# -- the sampled-data model against the firmware law, tick by tick -------------------------

def _firmware_law(p: ModelParams, n: int) -> np.ndarray:
    """The drive's per-tick law in double precision (firmware_c/core), with the exact
    plant; returns what the recorder stores: F_res after the plant held u_k."""
    from plant_emulator.physics import PlantParams
    from tests.plant_emulator.mock_drive import _Biquad

    ts = p.period_s
    g, h = p.g_dob, p.g_rfob
    qd_i = _Biquad((0, 0, g * g), (1, 2 * g, g * g), ts)
    qd_x = _Biquad((g * g, 0, 0), (1, 2 * g, g * g), ts)
    qr_i = _Biquad((0, 0, h * h), (1, 2 * h, h * h), ts)
    qr_x = _Biquad((h * h, 0, 0), (1, 2 * h, h * h), ts)
    plant = Plant(PlantParams(mass_kg=p.mass_kg, kt_n_per_a=p.kt_n_per_a,
                              amp_bandwidth_hz=p.amp_bandwidth_hz, amp_current_limit_a=1e3,
                              env_stiffness_n_per_m=p.stiffness_n_per_m,
                              env_damping_n_s_per_m=p.damping_n_s_per_m), ts)
    u_prev, out = 0.0, []
    for _ in range(n):
        x = plant.state.pos_m
        d_hat = p.kt_dob * qd_i(u_prev) - p.mass_dob * qd_x(x)
        f_hat = p.kt_rfob * qr_i(u_prev) - p.mass_rfob * qr_x(x)
        u = (p.mass_dob * p.cf * (p.force_cmd_n - f_hat) + d_hat) / p.kt_dob
        plant.step(u)
        out.append(plant.contact_force_n())
        u_prev = u
    return np.array(out)


@pytest.mark.parametrize("name", ["ktn1.0_mn0.8", "ktn1.2_mn1.0"])
def test_sampled_step_response_is_the_firmware_law_sample_by_sample(name):
    p = table1(name)
    n = 3000
    t, y = step_response(p, n * p.period_s)
    ref = _firmware_law(p, n)
    assert len(t) == len(y) == n
    assert t[1] - t[0] == pytest.approx(p.period_s)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-9 * p.force_cmd_n)
    # the continuous model is close but not equal: the test would see a wrong grid
    _, yc = step_response(p, n * p.period_s, kind=CONTINUOUS, amp=False)
    assert np.max(np.abs(yc - ref)) > 1e-6 * p.force_cmd_n


@pytest.mark.parametrize("name", NAMES)
def test_table1_references_within_half_a_percent(name, record_property):
    pr = predict(load_scenario(TABLE1 / f"{name}.toml"), boundary=False)
    ts_ref, ov_ref = REFERENCES[name]
    record_property("settling_s", pr.settling_time_s)
    record_property("overshoot_pct", pr.overshoot_pct)
    assert pr.stable and pr.sampled.stable
    assert pr.settling_time_s == pytest.approx(ts_ref, rel=0.005)
    assert pr.overshoot_pct == pytest.approx(ov_ref, rel=0.005)
    assert pr.steady_state_n == pytest.approx(15.0 / pr.params.kt_rfob * 0.1)
    # the sampled model should not be worse than the paper's continuous one
    assert abs(pr.settling_time_s - ts_ref) <= abs(pr.continuous.settling_time_s - ts_ref) \
        + 1.5e-4


def test_unstable_beyond_the_boundary_is_predicted_unstable():
    p = table1("ktn1.0_mn1.0").with_(mass_rfob=1.7)
    pr = predict(p, boundary=False)
    assert not pr.stable and not pr.continuous.stable
    assert pr.settling_time_s is None


# -- Table 2 -------------------------------------------------------------------------------

def test_table2_environment_interpretations():
    env = paper.table2_environment()
    assert env["stiffness_n_per_m"] == pytest.approx(26.38 ** 2 / 2.5)
    assert env["damping_n_s_per_m"] == 10.8
    pole = paper.table2_environment("closed_loop_pole")
    p = paper.table2_params(0.8, False, pole["stiffness_n_per_m"], 10.8)
    poles = np.asarray(closed_loop(p, CONTINUOUS, amp=False).poles())
    cx = poles[poles.imag > 0]
    assert abs(cx[np.argmax(cx.real)]) == pytest.approx(26.38, rel=1e-6)
    # the simple force-loop reading is within 10 % of the full model's
    assert pole["stiffness_n_per_m"] == pytest.approx(env["stiffness_n_per_m"], rel=0.1)


def test_table2_lead_raises_the_phase_margin_in_every_case():
    rows = paper.table2_margins()
    assert len(rows) == 6
    by = {(r["mv_kg"], r["compensated"]): r for r in rows}
    for mv in (0.94, 0.80, 0.70):
        comp, orig = by[(mv, True)], by[(mv, False)]
        assert comp["sampled_L1_pm_deg"] > orig["sampled_L1_pm_deg"] + 10, mv
        assert comp["continuous_L1_pm_deg"] > orig["continuous_L1_pm_deg"] + 10, mv
    # the downward mass fluctuation (Mv = 0.94 kg) is the one with the least margin
    assert by[(0.94, False)]["sampled_L1_pm_deg"] == min(
        r["sampled_L1_pm_deg"] for r in rows)


# -- the command -----------------------------------------------------------------------------

def test_cli_analyze_writes_json_and_plots(tmp_path, capsys):
    from hil.cli import main

    rc = main(["analyze", str(TABLE1 / "ktn1.0_mn1.0.toml"), "--out", str(tmp_path),
               "--no-boundary"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "settling 2 % [s]" in out and "L1 phase margin" in out
    d = json.loads((tmp_path / "prediction.json").read_text())
    assert d["settling_time_s"] == pytest.approx(0.4293, rel=0.005)
    for f in ("step.png", "bode_fres_fcmd.png", "bode_loops.png"):
        assert (tmp_path / f).stat().st_size > 1000
