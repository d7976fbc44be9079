"""hil.specs.fit_residuals (the estimate_lag search) against numpy's lstsq, lag by lag."""

from __future__ import annotations

import numpy as np

from hil.specs import fit_residuals


def _lstsq_residuals(x: np.ndarray, y: np.ndarray, lags: np.ndarray) -> np.ndarray:
    out = []
    for j in lags:
        xs, ys = x[:len(x) - j], y[j:]
        res = np.linalg.lstsq(np.column_stack([xs, np.ones_like(xs)]), ys, rcond=None)[1]
        out.append(float(res[0]) / len(xs) if len(res) else 0.0)
    return np.asarray(out)


def test_same_residuals_and_lag_as_lstsq() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(4000) * 1e-4
    truth = 0.1 * (1 - np.exp(-t / 0.02)) + 0.002 * np.sin(2 * np.pi * 30 * t)
    est = 1.2 * np.roll(truth, 17) + 0.003 + rng.normal(0, 1e-5, len(t))  # scaled, biased
    lags = np.arange(0, 200)
    ref = _lstsq_residuals(truth, est, lags)
    got = fit_residuals(truth, est, lags)
    assert np.allclose(got, ref, rtol=1e-9, atol=1e-18)
    assert int(np.argmin(got)) == int(np.argmin(ref)) == 17


def test_constant_truth_counts_zero_like_lstsq() -> None:
    y = np.random.default_rng(4).normal(size=300)
    lags = np.arange(5)
    assert np.array_equal(fit_residuals(np.full(300, 0.25), y, lags),
                          _lstsq_residuals(np.full(300, 0.25), y, lags))
