"""Specs: declared up front in the scenario, judged on the run's signals.

Each spec yields a Measurement (plain data: name, measured value, unit, the limit as
text, outcome). UNSET (the value could not be measured: no samples, never settled)
is an outcome of its own and fails the run.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from hil.scenario import Scenario, SpecDef
from hil.signals import SIGNALS, RunSignals

PASS, FAIL, UNSET = "PASS", "FAIL", "UNSET"


@dataclass
class Measurement:
    name: str
    kind: str
    signal: str
    value: float | None
    unit: str
    limit: str
    outcome: str
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _reference(spec: SpecDef, scn: Scenario, sig: RunSignals, default: str) -> float | None:
    exp = spec.params.get("expected", default)
    if exp == "ideal":
        return scn.ideal_force_n()
    if exp == "final":
        s = sig.get(spec.signal)
        if s is None:
            return None
        w = s.window(scn.duration_s * 0.9, scn.duration_s)
        return float(np.mean(w)) if len(w) else None
    return float(exp)


def _from_s(spec: SpecDef, scn: Scenario) -> float:
    if "from_s" in spec.params:
        return float(spec.params["from_s"])
    steps = [e.at_s for e in scn.events if e.kind == "force" and e.at_s is not None]
    return max(steps) if steps else 0.0


def evaluate(spec: SpecDef, scn: Scenario, sig: RunSignals) -> Measurement:
    unit = SIGNALS[spec.signal][1]
    s = sig.get(spec.signal)

    def m(value: float | None, u: str, limit: str, ok: bool | None, detail: str = "") -> (
            Measurement):
        outcome = UNSET if value is None or ok is None else (PASS if ok else FAIL)
        return Measurement(spec.name, spec.kind, spec.signal, value, u, limit, outcome, detail)

    if s is None or len(s.values) == 0:
        return m(None, unit, "", None, f"no samples of {spec.signal} in this run")

    if spec.kind == "steady_state":
        a, b = spec.params["window_s"]
        w = s.window(a, b)
        ref = _reference(spec, scn, sig, "ideal")
        tol = float(spec.params["tolerance_pct"])
        if ref is None or len(w) == 0:
            return m(None, unit, "", None, f"no samples in window [{a:g}, {b:g}] s")
        lo, hi = sorted((ref * (1 - tol / 100), ref * (1 + tol / 100)))
        mean = float(np.mean(w))
        err = (mean - ref) / ref * 100 if ref else math.inf
        return m(mean, unit, f"{_fmt(lo)} <= x <= {_fmt(hi)} ({_fmt(ref)} ± {tol:g} %)",
                 lo <= mean <= hi, f"error {err:+.3f} % over [{a:g}, {b:g}] s")

    if spec.kind == "settling_time":
        ref = _reference(spec, scn, sig, "final")
        band = float(spec.params.get("band_pct", 2.0))
        t0 = _from_s(spec, scn)
        if ref is None or ref == 0:
            return m(None, "s", "", None, "reference value is zero or unknown")
        mask = s.t_s >= t0 - 1e-12
        t, y = s.t_s[mask], s.values[mask]
        outside = np.nonzero(np.abs(y - ref) > band / 100 * abs(ref))[0]
        if len(outside) and outside[-1] == len(y) - 1:
            return m(None, "s", "", None,
                     f"still outside the ±{band:g} % band of {_fmt(ref)} at the end")
        ts = 0.0 if not len(outside) else float(t[outside[-1] + 1] - t0)
        lims = []
        ok = True
        if "min_s" in spec.params:
            lims.append(f"{_fmt(spec.params['min_s'])} <= x")
            ok &= ts >= float(spec.params["min_s"])
        if "max_s" in spec.params:
            lims.append(f"x <= {_fmt(spec.params['max_s'])}")
            ok &= ts <= float(spec.params["max_s"])
        return m(ts, "s", " and ".join(lims) or "measured", ok,
                 f"±{band:g} % of {_fmt(ref)} {unit}, from t = {t0:g} s")

    if spec.kind == "overshoot":
        ref = _reference(spec, scn, sig, "final")
        t0 = _from_s(spec, scn)
        if ref is None or ref == 0:
            return m(None, "%", "", None, "reference value is zero or unknown")
        y = s.values[s.t_s >= t0 - 1e-12]
        peak = float(np.max(y) if ref > 0 else np.min(y))
        ov = max(0.0, (peak - ref) / ref * 100)
        lim = float(spec.params["max_pct"])
        return m(ov, "%", f"x <= {lim:g}", ov <= lim, f"peak {_fmt(peak)} {unit}")

    if spec.kind == "stable":
        a, b = spec.params.get("window_s", [scn.duration_s * 0.8, scn.duration_s])
        w = s.window(a, b)
        if not np.all(np.isfinite(s.values)):
            return m(math.inf, "%", "finite", False, "non-finite samples")
        if len(w) < 4:
            return m(None, "%", "", None, f"too few samples in [{a:g}, {b:g}] s")
        half = len(w) // 2
        mean = float(np.mean(w))
        ripple = float(np.ptp(w)) / abs(mean) * 100 if mean else math.inf
        dev1 = float(np.sqrt(np.mean((w[:half] - mean) ** 2)))
        dev2 = float(np.sqrt(np.mean((w[half:] - mean) ** 2)))
        lim = float(spec.params.get("max_ripple_pct", 1.0))
        growing = dev2 > dev1 * 1.05 and dev2 > 1e-6 * abs(mean)
        return m(ripple, "%", f"x <= {lim:g}, not growing", ripple <= lim and not growing,
                 f"peak-to-peak over [{a:g}, {b:g}] s; deviation RMS {dev1:.3g} -> {dev2:.3g}")

    raise AssertionError(spec.kind)


def evaluate_all(scn: Scenario, sig: RunSignals) -> list[Measurement]:
    return [evaluate(s, scn, sig) for s in scn.specs]
