"""Step metrics (the same rules as hil/specs.py) and loop margins from frequency responses."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import brentq

if TYPE_CHECKING:
    import control


@dataclass
class StepMetrics:
    rise_time_s: float | None      # 10 % -> 90 % of the reference
    settling_time_s: float | None  # last exit from the band, as specs.settling_time
    overshoot_pct: float           # as specs.overshoot: max(0, peak/ref - 1)
    peak_time_s: float
    peak_n: float


def step_metrics(t: np.ndarray, y: np.ndarray, ref: float, band_pct: float = 2.0,
                 t0: float = 0.0) -> StepMetrics:
    """Metrics of a step response sampled at ``t``; ``ref`` is the value settled to."""
    m = t >= t0 - 1e-12
    t, y = t[m], y[m]
    out = np.nonzero(np.abs(y - ref) > band_pct / 100 * abs(ref))[0]
    if len(out) and out[-1] == len(y) - 1:
        settle = None
    else:
        settle = 0.0 if not len(out) else float(t[out[-1] + 1] - t0)
    i_pk = int(np.argmax(y) if ref > 0 else np.argmin(y))
    ov = max(0.0, (y[i_pk] - ref) / ref * 100)

    def first(frac: float) -> float | None:
        above = np.nonzero((y - frac * ref) * np.sign(ref) >= 0)[0]
        if not len(above):
            return None
        i = int(above[0])
        if i == 0:
            return float(t[0])
        # linear interpolation between the two samples around the crossing
        y0, y1 = y[i - 1], y[i]
        return float(t[i - 1] + (frac * ref - y0) / (y1 - y0) * (t[i] - t[i - 1]))

    t10, t90 = first(0.1), first(0.9)
    rise = None if t10 is None or t90 is None else t90 - t10
    return StepMetrics(rise, settle, float(ov), float(t[i_pk] - t0), float(y[i_pk]))


@dataclass
class LoopMargins:
    """Margins of 1 + L. Phase margins in degrees in (-180, 180]; gain margins as factors."""

    gain_margin: float             # the one nearest 0 dB; inf if the phase never crosses -180
    gain_margin_db: float
    phase_crossover_rad_s: float | None
    phase_margin_deg: float        # the smallest in magnitude; inf if |L| never crosses 1
    gain_crossover_rad_s: float | None
    stability_margin: float        # min |1 + L(jw)| over the grid
    open_loop_unstable_poles: int  # Nyquist: encirclements needed for closed-loop stability
    gain_margins: list[tuple[float, float]] = field(default_factory=list)   # (w, gm)
    phase_margins: list[tuple[float, float]] = field(default_factory=list)  # (w, pm)

    def to_dict(self) -> dict[str, Any]:
        return {k: _jsonable(v) for k, v in asdict(self).items()}


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def evaluate(sys: control.LTI, w: np.ndarray) -> np.ndarray:
    """Complex SISO response at angular frequencies ``w`` (z = e^{jwTs} when sampled)."""
    pts = np.exp(1j * w * sys.dt) if sys.isdtime(strict=True) else 1j * w
    return np.asarray(sys(pts, warn_infinite=False)).reshape(-1)


def frequency_grid(sys: control.LTI, n: int = 4000, w_min: float = 1e-1,
                   w_max: float = 1e6) -> np.ndarray:
    if sys.isdtime(strict=True):
        w_max = min(w_max, math.pi / sys.dt)
    return np.logspace(math.log10(w_min), math.log10(w_max), n)


def loop_margins(sys: control.LTI, w: np.ndarray | None = None) -> LoopMargins:
    """Gain and phase margins of the loop ``sys`` (characteristic 1 + L), by crossings on a
    dense grid refined with Brent's method. control.stability_margins works on the
    polynomial (or falls back to interpolation) and is unreliable for these 11th-12th
    order loops with poles spread over six decades, the sampled ones above all."""
    w = frequency_grid(sys) if w is None else w
    h = evaluate(sys, w)

    def at(x: float) -> complex:
        return complex(evaluate(sys, np.array([x]))[0])

    pms: list[tuple[float, float]] = []
    lg = np.log(np.maximum(np.abs(h), 1e-300))
    for i in np.nonzero(np.sign(lg[:-1]) != np.sign(lg[1:]))[0]:
        wc = brentq(lambda x: math.log(max(abs(at(x)), 1e-300)), w[i], w[i + 1], xtol=1e-12 * w[i])
        pm = math.degrees(np.angle(at(wc))) + 180.0
        pm = (pm + 180.0) % 360.0 - 180.0
        pms.append((wc, 180.0 if pm == -180.0 else pm))
    gms: list[tuple[float, float]] = []
    im = h.imag
    for i in np.nonzero(np.sign(im[:-1]) != np.sign(im[1:]))[0]:
        wp = brentq(lambda x: at(x).imag, w[i], w[i + 1], xtol=1e-12 * w[i])
        v = at(wp)
        if v.real < 0:
            gms.append((wp, 1.0 / abs(v.real)))
    if sys.isdtime(strict=True) and abs(w[-1] - math.pi / sys.dt) < 1e-9 * w[-1]:
        v = complex(h[-1])  # L is real at the Nyquist frequency
        if v.real < 0 and abs(v.imag) < 1e-9 * abs(v):
            gms.append((float(w[-1]), 1.0 / abs(v.real)))
    pm, wgc = min(pms, key=lambda p: abs(p[1]), default=(None, math.inf))[::-1]
    gm, wpc = min(gms, key=lambda g: abs(math.log(g[1])), default=(None, math.inf))[::-1]
    # poles on the boundary (the DOB's integrator when L1 is cut) count as not unstable
    poles = sys.poles()
    if sys.isdtime(strict=True):
        n_unst = int(np.sum(np.abs(poles) > 1 + 1e-9))
    else:
        n_unst = int(np.sum(poles.real > 1e-9 * max(1.0, float(np.max(np.abs(poles))))))
    return LoopMargins(
        gain_margin=float(gm), gain_margin_db=20 * math.log10(gm) if math.isfinite(gm)
        else math.inf, phase_crossover_rad_s=wpc, phase_margin_deg=float(pm),
        gain_crossover_rad_s=wgc, stability_margin=float(np.min(np.abs(1 + h))),
        open_loop_unstable_poles=n_unst, gain_margins=gms, phase_margins=pms)
