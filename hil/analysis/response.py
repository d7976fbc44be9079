"""Predictions for a scenario: step metrics, poles, resonance, loop margins, mass boundary."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hil.analysis.metrics import LoopMargins, evaluate, loop_margins, step_metrics
from hil.analysis.model import (
    CONTINUOUS,
    LOOPS,
    SAMPLED,
    ModelParams,
    closed_loop,
    open_loop,
)

if TYPE_CHECKING:
    from hil.scenario import Scenario

# simulate at least this long, and long enough for the slowest pole to decay
MIN_SIM_S, MAX_SIM_S = 1.0, 30.0


@dataclass
class ModelPrediction:
    """One model's predictions. ``kind`` is sampled or continuous; ``amp`` says whether the
    amplifier lag is in it (always in the sampled model, optional in the paper's)."""

    kind: str
    amp: bool
    steady_state_n: float
    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float
    peak_time_s: float
    peak_n: float
    poles: list[complex]          # s-plane; for the sampled model z-plane
    stable: bool
    max_growth_rate_per_s: float  # max Re(s), or max ln|z| / Ts
    resonance_rad_s: float | None  # peak of |F_res / F_cmd|
    resonance_peak_db: float | None  # relative to the DC gain
    margins: dict[str, LoopMargins] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["poles"] = [[p.real, p.imag] for p in self.poles]
        d["margins"] = {k: v.to_dict() for k, v in self.margins.items()}
        return d


@dataclass
class Prediction:
    """Top-level numbers are the sampled model's: the one a HIL run is compared with."""

    name: str
    params: ModelParams
    steady_state_n: float         # (Kt / Ktn_rfob) F_cmd
    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float
    peak_time_s: float
    poles: list[complex]
    stable: bool
    sampled: ModelPrediction
    continuous: ModelPrediction       # the paper's: ideal amplifier
    continuous_amp: ModelPrediction   # the paper's plus the amplifier lag
    eq13_mass_rfob_limit: float
    mass_boundary: dict[str, Any]

    @property
    def margins(self) -> dict[str, LoopMargins]:
        return self.sampled.margins

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "params": asdict(self.params),
            "steady_state_n": self.steady_state_n,
            "rise_time_s": self.rise_time_s,
            "settling_time_s": self.settling_time_s,
            "overshoot_pct": self.overshoot_pct,
            "peak_time_s": self.peak_time_s,
            "stable": self.stable,
            "eq13_mass_rfob_limit": self.eq13_mass_rfob_limit,
            "mass_boundary": self.mass_boundary,
            "sampled": self.sampled.to_dict(),
            "continuous": self.continuous.to_dict(),
            "continuous_amp": self.continuous_amp.to_dict(),
        }


def _params(scn: Scenario | ModelParams) -> ModelParams:
    return scn if isinstance(scn, ModelParams) else ModelParams.from_scenario(scn)


def growth_rate(poles: np.ndarray, dt: float | None) -> float:
    """Max real part in the s-plane; for z-plane poles ln|z| / Ts."""
    if dt:
        return float(np.max(np.log(np.maximum(np.abs(poles), 1e-300))) / dt)
    return float(np.max(poles.real))


def step_response(scn: Scenario | ModelParams, t: np.ndarray | float | None = None, *,
                  kind: str = SAMPLED, amp: bool = True,
                  force_cmd_n: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """F_res for an F_cmd step at t = 0, on the tick grid t_k = k Ts.

    ``t`` is a duration (s) or an array whose last value sets it; None: the scenario's
    duration (1 s for bare parameters). Sampled: the value at t_k is F_res at t_{k+1},
    after the plant held the drive's answer to SENSOR k, which is what the recorder
    stores at tick k; compare a run's ``force_true_n`` sample by sample. Continuous: F_res(t_k).
    """
    import control as ct

    p = _params(scn)
    if t is None:
        dur = scn.duration_s if not isinstance(scn, ModelParams) else 1.0
    else:
        dur = float(np.max(t)) if np.ndim(t) else float(t)
    n = max(2, round(dur / p.period_s))
    f = p.force_cmd_n if force_cmd_n is None else force_cmd_n
    cl = closed_loop(p, kind, amp)[0, 0]
    k = np.arange(n + 1)
    tt = k * p.period_s
    r = ct.forced_response(cl, T=tt, U=np.full(n + 1, f))
    y = np.asarray(r.outputs).reshape(-1)
    if kind == SAMPLED:
        return tt[:-1], y[1:]
    return tt[:-1], y[:-1]


def freq_response(scn: Scenario | ModelParams, w: np.ndarray, *, kind: str = SAMPLED,
                  amp: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """|F_res / F_cmd| (absolute) and phase (degrees, unwrapped) at ``w`` rad/s."""
    p = _params(scn)
    h = evaluate(closed_loop(p, kind, amp)[0, 0], np.asarray(w, float))
    return np.abs(h), np.degrees(np.unwrap(np.angle(h)))


def _resonance(p: ModelParams, kind: str, amp: bool) -> tuple[float | None, float | None]:
    from scipy.optimize import minimize_scalar

    w = np.logspace(-1, math.log10(math.pi / p.period_s) - 1e-6, 3000)
    cl = closed_loop(p, kind, amp)[0, 0]
    mag = np.abs(evaluate(cl, w))
    i = int(np.argmax(mag))
    dc = abs(p.ideal_force_gain)
    if i in (0, len(w) - 1) or mag[i] <= dc * (1 + 1e-9):
        return None, None
    res = minimize_scalar(lambda lw: -abs(evaluate(cl, np.array([10 ** lw]))[0]),
                          bracket=(math.log10(w[i - 1]), math.log10(w[i]),
                                   math.log10(w[i + 1])))
    wr = float(10 ** res.x)
    return wr, float(20 * math.log10(-res.fun / dc))


def predict_model(p: ModelParams, kind: str, amp: bool = True,
                  duration_s: float | None = None) -> ModelPrediction:
    cl = closed_loop(p, kind, amp)
    poles = np.asarray(cl.poles())
    dt = p.period_s if kind == SAMPLED else None
    rate = growth_rate(poles, dt)
    stable = rate < 0
    ref = p.ideal_force_gain * p.force_cmd_n
    # long enough for the slowest mode to fall below 1e-4 (ln 1e4 = 9.2 time constants)
    slow = 9.2 / -rate if stable and rate < 0 else MIN_SIM_S
    dur = min(MAX_SIM_S, max(MIN_SIM_S, duration_s or 0.0, slow))
    t, y = step_response(p, dur, kind=kind, amp=amp)
    sm = step_metrics(t, y, ref)
    wr, pk = _resonance(p, kind, amp)
    margins = {name: loop_margins(open_loop(p, kind, name, amp)) for name in LOOPS}
    return ModelPrediction(
        kind=kind, amp=amp or kind == SAMPLED, steady_state_n=float(cl.dcgain()[0, 0]) *
        p.force_cmd_n, rise_time_s=sm.rise_time_s, settling_time_s=sm.settling_time_s,
        overshoot_pct=sm.overshoot_pct, peak_time_s=sm.peak_time_s, peak_n=sm.peak_n,
        poles=[complex(x) for x in sorted(poles, key=lambda z: (-abs(z), z.imag))]
        if kind == SAMPLED else [complex(x) for x in sorted(poles, key=lambda s: (-s.real,
                                                                                   s.imag))],
        stable=bool(stable), max_growth_rate_per_s=rate, resonance_rad_s=wr,
        resonance_peak_db=pk, margins=margins)


def _max_rate(p: ModelParams, kind: str, amp: bool) -> float:
    poles = np.asarray(closed_loop(p, kind, amp).poles())
    return growth_rate(poles, p.period_s if kind == SAMPLED else None)


def stability_crossings(p: ModelParams, kind: str, amp: bool, hi: float,
                        n: int = 60, rtol: float = 1e-6) -> list[float]:
    """Values of Mn_rfob in (0, hi] where the closed loop changes between stable and not:
    a scan, then bisection on the sign of the largest pole growth rate."""
    ms = np.linspace(0.0, hi, n + 1)
    ok = [_max_rate(p.with_(mass_rfob=float(m)), kind, amp) < 0 for m in ms]
    out = []
    for i in range(n):
        if ok[i] == ok[i + 1]:
            continue
        lo, up = float(ms[i]), float(ms[i + 1])
        while up - lo > rtol * max(up, 1e-12):
            mid = 0.5 * (lo + up)
            if (_max_rate(p.with_(mass_rfob=mid), kind, amp) < 0) == ok[i]:
                lo = mid
            else:
                up = mid
        out.append(0.5 * (lo + up))
    return out


def mass_boundary(scn: Scenario | ModelParams) -> dict[str, Any]:
    """The eq. (13) limit on Mn_rfob against the exact one from the closed-loop poles.

    ``upper_*``: the smallest Mn_rfob above the scenario's value where the loop turns
    unstable (None if it is unstable there already, or none below 3x the eq. 13 limit);
    ``crossings_*``: every change of stability in [0, 3x eq. 13 limit]. Models: the
    paper's (ideal amplifier), with the amplifier lag, and the sampled one.
    """
    p = _params(scn)
    eq13 = p.eq13_mass_rfob_limit
    hi = 3.0 * max(eq13, p.mass_rfob, 1e-3)
    out: dict[str, Any] = {"eq13_limit": eq13, "mass_rfob": p.mass_rfob}
    for key, kind, amp in (("continuous", CONTINUOUS, False),
                           ("continuous_amp", CONTINUOUS, True), ("sampled", SAMPLED, True)):
        cr = stability_crossings(p, kind, amp, hi)
        stable_now = _max_rate(p, kind, amp) < 0
        above = [c for c in cr if c > p.mass_rfob]
        upper = above[0] if stable_now and above else None
        out[f"crossings_{key}"] = cr
        out[f"upper_{key}"] = upper
        out[f"gap_{key}"] = None if upper is None else upper - eq13
        out[f"gap_{key}_pct"] = None if upper is None else (upper - eq13) / eq13 * 100
    return out


def predict(scn: Scenario | ModelParams, *, boundary: bool = True) -> Prediction:
    """All predictions for a scenario (or bare parameters). ``boundary=False`` skips the
    Mn_rfob bisections (the slow part, about a second)."""
    p = _params(scn)
    dur = None if isinstance(scn, ModelParams) else scn.duration_s
    name = "parameters" if isinstance(scn, ModelParams) else scn.name
    s = predict_model(p, SAMPLED, True, dur)
    c = predict_model(p, CONTINUOUS, False, dur)
    ca = predict_model(p, CONTINUOUS, True, dur)
    mb = mass_boundary(p) if boundary else {"eq13_limit": p.eq13_mass_rfob_limit}
    return Prediction(
        name=name, params=p, steady_state_n=p.ideal_force_gain * p.force_cmd_n,
        rise_time_s=s.rise_time_s, settling_time_s=s.settling_time_s,
        overshoot_pct=s.overshoot_pct, peak_time_s=s.peak_time_s, poles=s.poles,
        stable=s.stable, sampled=s, continuous=c, continuous_amp=ca,
        eq13_mass_rfob_limit=p.eq13_mass_rfob_limit, mass_boundary=mb)
