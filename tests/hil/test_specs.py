"""Specs on synthetic signals whose answers are known in closed form."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal as sps

from hil.scenario import Scenario, parse_scenario
from hil.signals import RunSignals
from hil.specs import FAIL, PASS, UNSET, EvalContext, SpecDef, evaluate

TS = 1e-4
ZETA, WN = 0.3, 25.0


def _scn(duration: float = 2.0) -> Scenario:
    return parse_scenario(Path("synthetic.toml"), {
        "scenario": {"duration_s": duration},
        "events": [{"at_s": 0.0, "kind": "force", "force_cmd_n": 0.1}]})


def _second_order(n: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * TS
    wd = WN * math.sqrt(1 - ZETA**2)
    y = 0.1 * (1 - np.exp(-ZETA * WN * t) * (np.cos(wd * t) + ZETA / math.sqrt(1 - ZETA**2)
                                              * np.sin(wd * t)))
    return t, y


def _sig(**series: np.ndarray) -> RunSignals:
    sig = RunSignals(TS)
    for name, v in series.items():
        sig.put(name, np.arange(len(v)), v)
    return sig


def _spec(kind: str, signal: str = "force_true_n", **params: object) -> SpecDef:
    return SpecDef("x", kind, signal, dict(params))


def test_overshoot_peak_time_and_decay_ratio_match_closed_forms():
    _, y = _second_order()
    sig, scn = _sig(force_true_n=y), _scn()
    beta = ZETA / math.sqrt(1 - ZETA**2)
    ov = evaluate(_spec("overshoot", expected=0.1, max_pct=50), scn, sig)
    assert ov.outcome == PASS and ov.value == pytest.approx(100 * math.exp(-math.pi * beta),
                                                             rel=1e-3)
    pt = evaluate(_spec("peak_time", expected=0.1), scn, sig)
    assert pt.value == pytest.approx(math.pi / (WN * math.sqrt(1 - ZETA**2)), abs=2 * TS)
    dr = evaluate(_spec("decay_ratio", expected=0.1, max=0.5), scn, sig)
    assert dr.value == pytest.approx(math.exp(-2 * math.pi * beta), rel=1e-3)
    assert evaluate(_spec("decay_ratio", expected=0.1, max=0.1), scn, sig).outcome == FAIL


def test_settling_time_and_band():
    t, y = _second_order()
    sig, scn = _sig(force_true_n=y), _scn()
    out = np.nonzero(np.abs(y - 0.1) > 0.002)[0]
    expected = t[out[-1] + 1]
    m = evaluate(_spec("settling_time", expected=0.1, max_s=1.0), scn, sig)
    assert m.value == pytest.approx(expected) and m.outcome == PASS
    assert evaluate(_spec("settling_time", expected=0.1, max_s=0.1), scn, sig).outcome == FAIL
    # never settles in a short run: UNSET, not a number
    short = _sig(force_true_n=y[:1000])
    assert evaluate(_spec("settling_time", expected=0.1), _scn(0.1), short).outcome == UNSET


def test_relative_to_prediction_and_unset_without_one():
    _, y = _second_order()
    sig, scn = _sig(force_true_n=y), _scn()
    spec = _spec("overshoot", expected=0.1, relative_to="predicted", tolerance_pct=3)
    true_ov = 100 * math.exp(-math.pi * ZETA / math.sqrt(1 - ZETA**2))
    ok = evaluate(spec, scn, sig, EvalContext(prediction={"overshoot_pct": true_ov * 1.02}))
    bad = evaluate(spec, scn, sig, EvalContext(prediction={"overshoot_pct": true_ov * 1.05}))
    assert ok.outcome == PASS and ok.predicted == pytest.approx(true_ov * 1.02)
    assert bad.outcome == FAIL
    assert evaluate(spec, scn, sig).outcome == UNSET


def test_envelope_against_predicted_response():
    t, y = _second_order()
    sig, scn = _sig(force_true_n=y + 0.001 * np.sin(40 * t)), _scn()
    pred = {"step": {"t_s": t.tolist(), "force_n": y.tolist()}}
    m = evaluate(_spec("envelope", tolerance_pct=2), scn, sig, EvalContext(prediction=pred))
    assert m.value == pytest.approx(1.0, rel=1e-3) and m.outcome == PASS
    assert evaluate(_spec("envelope", tolerance_pct=0.5), scn, sig,
                    EvalContext(prediction=pred)).outcome == FAIL


def test_estimate_bias_and_lag():
    _, y = _second_order()
    lag = 37
    est = np.concatenate([np.zeros(lag), y[:-lag]]) + 0.0005
    sig, scn = _sig(force_true_n=y, force_hat_n=est), _scn()
    b = evaluate(_spec("estimate_bias", "force_hat_n", window_s=[1.5, 2.0], max_pct=1), scn, sig)
    assert b.value == pytest.approx(0.5, abs=0.01) and b.outcome == PASS
    lg = evaluate(_spec("estimate_lag", "force_hat_n", max_s=0.01), scn, sig)
    assert lg.value == pytest.approx(lag * TS)
    # a scale error (Ktn_rfob != Kt) does not move the lag
    scaled = _sig(force_true_n=y, force_hat_n=1.2 * est)
    assert evaluate(_spec("estimate_lag", "force_hat_n"), scn, scaled).value == pytest.approx(
        lag * TS)


def test_growth_rate_of_an_oscillation():
    t = np.arange(20000) * TS
    for sigma in (-3.0, 2.0):
        y = 0.1 + 0.01 * np.exp(sigma * t) * np.sin(2 * math.pi * 50 * t)
        m = evaluate(_spec("growth_rate", window_s=[0.2, 1.8]), _scn(), _sig(force_true_n=y))
        assert m.value == pytest.approx(sigma, abs=0.05)


def test_resonance_from_a_chirp_through_a_known_filter():
    t = np.arange(60000) * TS
    f0, f1, dur = 2.0, 30.0, t[-1]
    u = 0.05 * np.sin(2 * math.pi * (f0 * t + (f1 - f0) * t**2 / (2 * dur)))
    zeta, wn = 0.15, 2 * math.pi * 10
    _, y, _ = sps.lsim(([wn**2], [1, 2 * zeta * wn, wn**2]), u, t)
    sig, scn = _sig(force_true_n=y, force_cmd_n=u), _scn(6.0)
    f = evaluate(_spec("resonance_frequency", window_s=[0, 6.0]), scn, sig)
    wr = wn * math.sqrt(1 - 2 * zeta**2) / (2 * math.pi)
    assert f.value == pytest.approx(wr, rel=0.03)
    pk = evaluate(_spec("resonance_peak", window_s=[0, 6.0]), scn, sig)
    assert pk.value == pytest.approx(1 / (2 * zeta * math.sqrt(1 - zeta**2)), rel=0.05)


def test_timing_counts():
    scn, sig = _scn(), _sig(force_true_n=np.zeros(10))
    ctx = EvalContext(counters={"late": 0, "missing": 2, "malformed": 0}, stale_actuations=0)
    assert evaluate(_spec("timing"), scn, sig, ctx).outcome == FAIL
    assert evaluate(_spec("timing", max_missing=2), scn, sig, ctx).outcome == PASS
