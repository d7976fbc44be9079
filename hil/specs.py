"""Specs: declared up front in the scenario, judged on the run's signals.

Each spec kind is declared once, in SPEC_KINDS: its keys, its measurement and its check.
Each spec yields a Measurement (plain data: name, measured value, unit, the limit as
text, outcome). A spec without a limit is a measurement (MEASURED): reported, never a
verdict. UNSET (the value could not be measured: no samples, never settled, no
prediction to compare with) is an outcome of its own and fails the run. A spec may
compare with the control model's prediction (``relative_to = "predicted"``,
``expected = "predicted"``, ``envelope``); the prediction comes from hil.predictions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hil.columns import all_finite, chunks
from hil.signals import SIGNALS, RunSignals, Series
from plant_emulator.timeline import FAULT_KINDS
from protocols import drive_states, fault_codes

if TYPE_CHECKING:
    from hil.scenario import Scenario

PASS, FAIL, UNSET = "PASS", "FAIL", "UNSET"
# a spec that gives no limit: its value is reported, and judges nothing
MEASURED = "MEASURED"


@dataclass
class SpecDef:
    name: str
    kind: str
    signal: str
    params: dict[str, Any]
    doc: str = ""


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
    predicted: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class EvalContext:
    """What specs need beyond the signals: the prediction and the rig's counters."""

    prediction: dict[str, Any] | None = None
    counters: dict[str, float] = field(default_factory=dict)
    stale_actuations: int = 0
    status: list[tuple[int, dict[str, float]]] | None = None  # STATUS frames (tick, values)


class _UnsetError(Exception):
    pass


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _pred(ctx: EvalContext, key: str) -> float:
    p = ctx.prediction
    if p is None or p.get(key) is None:
        raise _UnsetError(f"no prediction of {key} for this scenario")
    return float(p[key])


def _reference(spec: SpecDef, scn: Scenario, s: Series, ctx: EvalContext,
               default: str) -> float:
    exp = spec.params.get("expected", default)
    if exp == "ideal":
        return scn.ideal_force_n()
    if exp == "predicted":
        return _pred(ctx, "steady_state_n")
    if exp == "final":
        w = s.window(scn.duration_s * 0.9, scn.duration_s)
        if not len(w):
            raise _UnsetError("no samples in the last 10 % of the run")
        return float(np.mean(w))
    return float(exp)


def _from_s(spec: SpecDef, scn: Scenario) -> float:
    if "from_s" in spec.params:
        return float(spec.params["from_s"])
    steps = [e.at_s for e in scn.events if e.kind == "force" and e.at_s is not None]
    return max(steps) if steps else 0.0


def _after(s: Series, t0: float) -> tuple[np.ndarray, np.ndarray]:
    m = s.span(t0, math.inf, 1e-12)
    return s.t_s[m], s.values[m]


def _window(spec: SpecDef, scn: Scenario, default: tuple[float, float]) -> tuple[float, float]:
    w = spec.params.get("window_s", default)
    return float(w[0]), float(w[1])


def fit_residuals(x: np.ndarray, y: np.ndarray, lags: np.ndarray) -> np.ndarray:
    """Per lag j, the mean squared residual of the least-squares fit
    y[j:] = a x[:n-j] + b, from running sums and one FFT cross-correlation (one lstsq
    per lag cost a SIL run 60 ms). Both series are centred first, which changes no
    residual but keeps the sums from cancelling (against lstsq: 1e-12 relative at the
    minimum); a fit whose x does not vary (rank 1) counts 0, as lstsq reports it."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n_all = len(x)
    j = np.asarray(lags, dtype=np.int64)
    if n_all == 0 or len(j) == 0:
        return np.zeros(len(j))
    xs, ys = x - x.mean(), y - y.mean()
    cx, cxx = np.cumsum(xs), np.cumsum(xs * xs)
    ry, ryy = np.cumsum(ys[::-1])[::-1], np.cumsum((ys * ys)[::-1])[::-1]
    m = 1 << (2 * n_all - 1).bit_length()  # zero padding: no wrap-around
    sxy = np.fft.irfft(np.conj(np.fft.rfft(xs, m)) * np.fft.rfft(ys, m), m)[j]
    n = n_all - j
    sx, sxx, sy, syy = cx[n - 1], cxx[n - 1], ry[j], ryy[j]
    vxx = sxx - sx * sx / n
    scale = max(float(np.max(np.abs(x))), 1e-300)
    ok = vxx > n * (1e-12 * scale) ** 2
    sse = (syy - sy * sy / n) - (sxy - sx * sy / n) ** 2 / np.where(ok, vxx, 1.0)
    return np.where(ok, np.maximum(sse, 0.0) / n, 0.0)


def _first(n: int, cond: Callable[[slice], np.ndarray]) -> int | None:
    """The first index i < n where cond holds (cond(s): its values on slice s), a chunk
    at a time: no temporary as long as the series."""
    for s in chunks(n):
        hit = np.flatnonzero(cond(s))
        if len(hit):
            return s.start + int(hit[0])
    return None


def _last(n: int, cond: Callable[[slice], np.ndarray]) -> int | None:
    for s in reversed(chunks(n)):
        hit = np.flatnonzero(cond(s))
        if len(hit):
            return s.start + int(hit[-1])
    return None


def _arg_extreme(y: np.ndarray, largest: bool) -> int:
    """np.argmax (argmin) a chunk at a time: the first extreme, or the first NaN."""
    if not len(y):  # np.argmax's own error
        return int(np.argmax(y) if largest else np.argmin(y))
    best, at = None, 0
    for s in chunks(len(y)):
        i = int(np.argmax(y[s]) if largest else np.argmin(y[s]))
        v = float(y[s.start + i])
        if math.isnan(v):
            return s.start + i
        if best is None or (v > best if largest else v < best):
            best, at = v, s.start + i
    return at


def extreme(y: np.ndarray, largest: bool) -> float:
    """np.max (min) a chunk at a time (NaN if any is)."""
    parts = [np.max(y[s]) if largest else np.min(y[s]) for s in chunks(len(y))]
    return float(np.max(parts) if largest else np.min(parts))


def step_time(kind: str, t: np.ndarray, y: np.ndarray, ref: float, t0: float,
              band_pct: float) -> float:
    """Settling (last exit from the band), rise (10 % to 90 %) or peak time, from t0.
    A chunk at a time (hil.columns): the series may be a long run's, on disk."""
    n = len(y)
    if kind == "settling_time":
        band = band_pct / 100 * abs(ref)
        last = _last(n, lambda s: np.abs(y[s] - ref) > band)
        if last is not None and last == n - 1:
            raise _UnsetError(f"still outside the ±{band_pct:g} % band of {_fmt(ref)} at the end")
        return 0.0 if last is None else float(t[last + 1] - t0)
    if kind == "rise_time":
        y0 = y[0]

        def frac(s: slice) -> np.ndarray:
            return (y[s] - y0) / (ref - y0) if ref != y0 else np.zeros_like(y[s])

        i10 = _first(n, lambda s: frac(s) >= 0.1) or 0
        i90 = _first(n, lambda s: frac(s) >= 0.9) or 0
        if frac(slice(i90, i90 + 1))[0] < 0.9:
            raise _UnsetError("never reached 90 % of the reference")
        return float(t[i90] - t[i10])
    if kind == "peak_time":
        i = _arg_extreme(y, ref > 0)
        return float(t[i] - t0)
    raise AssertionError(kind)


def _peaks(e: np.ndarray) -> np.ndarray:
    """Indexes of local extrema of e (sign changes of the slope)."""
    d = np.diff(e)
    return np.nonzero((d[:-1] > 0) & (d[1:] <= 0) | (d[:-1] < 0) & (d[1:] >= 0))[0] + 1


def _limits(spec: SpecDef, value: float, lo_key: str = "min", hi_key: str = "max") -> (
        tuple[str, bool | None]):
    parts, ok = [], True
    if lo_key in spec.params:
        parts.append(f"{_fmt(spec.params[lo_key])} <= x")
        ok &= value >= float(spec.params[lo_key])
    if hi_key in spec.params:
        parts.append(f"x <= {_fmt(spec.params[hi_key])}")
        ok &= value <= float(spec.params[hi_key])
    if not parts:
        return "none (a measurement)", None
    return " and ".join(parts), ok


def _relative(spec: SpecDef, value: float, predicted: float) -> tuple[str, bool]:
    tol = float(spec.params["tolerance_pct"])
    band = abs(predicted) * tol / 100
    return (f"{_fmt(predicted - band)} <= x <= {_fmt(predicted + band)} "
            f"(predicted {_fmt(predicted)} ± {tol:g} %)", abs(value - predicted) <= band)


def frequency_response(sig: RunSignals, out: str, inp: str, a: float, b: float) -> (
        tuple[np.ndarray, np.ndarray]):
    """|H(f)| of out/in over [a, b] from the FFT ratio (a chirp or sine excitation)."""
    so, si = sig.get(out), sig.get(inp)
    if so is None or si is None:
        raise _UnsetError(f"no samples of {out} or {inp}")
    y, u = so.window(a, b), si.window(a, b)
    n = min(len(y), len(u))
    if n < 16:
        raise _UnsetError(f"too few samples in [{a:g}, {b:g}] s")
    y, u = y[:n] - np.mean(y[:n]), u[:n] - np.mean(u[:n])
    # a chirp fills its record: a flat-topped window keeps the ratio of the spectra close
    # to H where a Hann window would bias the peak by several percent
    from scipy.signal.windows import tukey
    win = tukey(n, 0.1)
    fy, fu = np.fft.rfft(y * win), np.fft.rfft(u * win)
    f = np.fft.rfftfreq(n, sig.period_s)
    strong = np.abs(fu) > 0.05 * np.max(np.abs(fu))  # where the excitation has energy
    if strong.sum() < 5:
        raise _UnsetError("the input has no band of frequencies to measure over")
    return f[strong], np.abs(fy[strong] / fu[strong])


def _resonance(sig: RunSignals, spec: SpecDef, scn: Scenario) -> tuple[float, float]:
    a, b = _window(spec, scn, (0.0, scn.duration_s))
    f, mag = frequency_response(sig, spec.signal, spec.params.get("input", "force_cmd_n"), a, b)
    i = int(np.argmax(mag))
    if 0 < i < len(mag) - 1:  # parabolic interpolation of the peak on a log scale
        la, lb, lc = np.log(mag[i - 1:i + 2])
        den = la - 2 * lb + lc
        off = 0.5 * (la - lc) / den if den else 0.0
        df = f[i + 1] - f[i]
        return float(f[i] + off * df), float(np.exp(lb - 0.25 * (la - lc) * off))
    return float(f[i]), float(mag[i])


@dataclass(frozen=True)
class Result:
    """What a kind measured; ``ok`` None: the spec gives no limit (a measurement only)."""

    value: float
    unit: str
    limit: str
    ok: bool | None
    detail: str = ""
    predicted: float | None = None


def _timing(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    c = ctx.counters
    vals = {"late": c.get("late", 0), "missing": c.get("missing", 0),
            "malformed": c.get("malformed", 0), "stale": ctx.stale_actuations}
    ok = all(vals[n] <= float(spec.params.get(f"max_{n}", 0)) for n in vals)
    lim = ", ".join(f"{n} <= {spec.params.get(f'max_{n}', 0):g}" for n in vals)
    return Result(float(sum(vals.values())), "frames", lim, ok,
                  ", ".join(f"{n} {v:g}" for n, v in vals.items()))


def _series(spec: SpecDef, sig: RunSignals) -> Series:
    s = sig.get(spec.signal)
    if s is None or len(s.values) == 0:
        raise _UnsetError(f"no samples of {spec.signal} in this run")
    return s


def _latency(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    s = _series(spec, sig)  # NaN = no ACTUATION within the tick
    ok_v = s.values[np.isfinite(s.values)]
    if spec.kind == "missed_per_s":
        span = len(s.values) * sig.period_s
        rate = float(np.sum(~np.isfinite(s.values))) / span
        return Result(rate, "1/s", f"x <= {_fmt(float(spec.params['max']))}",
                      rate <= float(spec.params["max"]),
                      f"{int(np.sum(~np.isfinite(s.values)))} of {len(s.values)} ticks")
    if not len(ok_v):
        raise _UnsetError("no tick got its ACTUATION")
    p99 = float(np.percentile(ok_v, 99))
    return Result(p99, "us", f"x <= {_fmt(float(spec.params['max_us']))}",
                  p99 <= float(spec.params["max_us"]),
                  f"p50 {np.percentile(ok_v, 50):.3g} us, max {np.max(ok_v):.3g} us")


def _steady_state(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    s = _series(spec, sig)
    a, b = _window(spec, scn, (0, 0))
    w = s.window(a, b)
    if not len(w):
        raise _UnsetError(f"no samples in window [{a:g}, {b:g}] s")
    ref = _reference(spec, scn, s, ctx, "ideal")
    tol = float(spec.params["tolerance_pct"])
    lo, hi = sorted((ref * (1 - tol / 100), ref * (1 + tol / 100)))
    mean = float(np.mean(w))
    err = (mean - ref) / ref * 100 if ref else math.inf
    return Result(mean, SIGNALS[spec.signal][1],
                  f"{_fmt(lo)} <= x <= {_fmt(hi)} ({_fmt(ref)} ± {tol:g} %)",
                  lo <= mean <= hi, f"error {err:+.3f} % over [{a:g}, {b:g}] s",
                  ref if spec.params.get("expected") == "predicted" else None)


_PREDICTED_KEY = {"settling_time": "settling_time_s", "rise_time": "rise_time_s",
                  "peak_time": "peak_time_s", "overshoot": "overshoot_pct",
                  "resonance_frequency": "resonance_hz", "resonance_peak": "resonance_peak"}


def _checked(spec: SpecDef, ctx: EvalContext, v: float, unit: str, detail: str,
             lo_key: str = "min", hi_key: str = "max") -> Result:
    """Against the prediction (relative_to) or the spec's own limits, if any."""
    if "relative_to" in spec.params:
        pred = _pred(ctx, _PREDICTED_KEY[spec.kind])
        lim, ok = _relative(spec, v, pred)
        return Result(v, unit, lim, ok, detail, pred)
    lim, lim_ok = _limits(spec, v, lo_key, hi_key)
    return Result(v, unit, lim, lim_ok, detail)


def _step_time(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    s = _series(spec, sig)
    ref = _reference(spec, scn, s, ctx, "final")
    if ref == 0:
        raise _UnsetError("reference value is zero")
    band = float(spec.params.get("band_pct", 2.0))
    t0 = _from_s(spec, scn)
    t, y = _after(s, t0)
    v = step_time(spec.kind, t, y, ref, t0, band)
    detail = f"of {_fmt(ref)} {SIGNALS[spec.signal][1]} from t = {t0:g} s" + (
        f", ±{band:g} % band" if spec.kind == "settling_time" else "")
    return _checked(spec, ctx, v, "s", detail, "min_s", "max_s")


def _overshoot(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    s = _series(spec, sig)
    ref = _reference(spec, scn, s, ctx, "final")
    if ref == 0:
        raise _UnsetError("reference value is zero")
    _, y = _after(s, _from_s(spec, scn))
    peak = extreme(y, ref > 0)
    ov = max(0.0, (peak - ref) / ref * 100)
    return _checked(spec, ctx, ov, "%", f"peak {_fmt(peak)} {SIGNALS[spec.signal][1]}",
                    "min_pct", "max_pct")


def _stable(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    s = _series(spec, sig)
    a, b = _window(spec, scn, (scn.duration_s * 0.8, scn.duration_s))
    w = s.window(a, b)
    if not all_finite(s.values):
        return Result(math.inf, "%", "finite", False, "non-finite samples")
    if len(w) < 4:
        raise _UnsetError(f"too few samples in [{a:g}, {b:g}] s")
    half = len(w) // 2
    mean = float(np.mean(w))
    ripple = float(np.ptp(w)) / abs(mean) * 100 if mean else math.inf
    dev1 = float(np.sqrt(np.mean((w[:half] - mean) ** 2)))
    dev2 = float(np.sqrt(np.mean((w[half:] - mean) ** 2)))
    lim = float(spec.params.get("max_ripple_pct", 1.0))
    growing = dev2 > dev1 * 1.05 and dev2 > 1e-6 * abs(mean)
    return Result(ripple, "%", f"x <= {lim:g}, not growing", ripple <= lim and not growing,
                  f"peak-to-peak over [{a:g}, {b:g}] s; deviation RMS {dev1:.3g} -> {dev2:.3g}")


def _oscillation(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    s = _series(spec, sig)
    ref = _reference(spec, scn, s, ctx, "final")
    t, y = _after(s, _from_s(spec, scn))
    e = y - ref
    idx = _peaks(e)
    band = float(spec.params.get("band_pct", 2.0)) / 100 * abs(ref)
    big = idx[np.abs(e[idx]) > band]
    if spec.kind == "oscillation_peaks":
        return _checked(spec, ctx, float(len(big)), "peaks",
                        f"extrema beyond ±{spec.params.get('band_pct', 2.0):g} % of {_fmt(ref)}")
    maxima = [i for i in idx if e[i] > 0]
    if len(maxima) < 2 or e[maxima[0]] <= 0:
        raise _UnsetError("fewer than two overshoots to compare")
    ratio = float(e[maxima[1]] / e[maxima[0]])
    return _checked(spec, ctx, ratio, "", f"2nd/1st overshoot at t = {t[maxima[0]]:.4g}, "
                    f"{t[maxima[1]]:.4g} s")


def _growth_rate(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    # fit ln|peak| over the peaks of the linear range: above a noise floor (encoder
    # quantization) and below half the mean (beyond it an object that pushes and
    # never pulls would let go, and the loop is no longer the linear one)
    s = _series(spec, sig)
    a, b = _window(spec, scn, (0, 0))
    m = s.span(a, b)
    t, y = s.t_s[m], s.values[m]
    if not len(y):
        raise _UnsetError(f"no samples in [{a:g}, {b:g}] s")
    level = abs(scn.ideal_force_n()) or abs(float(np.median(y)))
    e = y - level
    idx = _peaks(e)
    amp = np.abs(e[idx])
    keep = (amp > 1e-4 * level) & (amp < 0.5 * level)
    # stop at the first peak past the ceiling: what follows is not linear any more
    over = np.nonzero(amp >= 0.5 * level)[0]
    if len(over):
        keep[over[0]:] = False
    idx = idx[keep]
    if len(idx) < 4:
        raise _UnsetError(f"fewer than 4 oscillation peaks in the linear range in "
                          f"[{a:g}, {b:g}] s")
    slope = float(np.polyfit(t[idx], np.log(np.abs(e[idx])), 1)[0])
    return _checked(spec, ctx, slope, "1/s", f"fit of ln|peak| over {len(idx)} peaks")


def _envelope(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    s = _series(spec, sig)
    p = ctx.prediction
    if p is None or "step" not in p:
        raise _UnsetError("no predicted response for this scenario")
    pt = np.asarray(p["step"]["t_s"])
    py = np.asarray(p["step"]["force_n"])
    a, b = _window(spec, scn, (0.0, scn.duration_s))
    m = s.span(a, b)
    yp = np.interp(s.t_s[m], pt, py)
    dev = np.abs(s.values[m] - yp)
    fc = abs(scn.final_force_cmd_n()) or 1.0
    worst = float(np.max(dev) / fc * 100)
    tol = float(spec.params["tolerance_pct"])
    i = int(np.argmax(dev))
    return Result(worst, "%", f"x <= {tol:g} (of |F_cmd|, around the prediction)",
                  worst <= tol, f"largest deviation at t = {s.t_s[m][i]:.4g} s")


def _estimate(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    s = _series(spec, sig)
    truth = sig.get(spec.params.get("truth", "force_true_n"))
    if truth is None:
        raise _UnsetError("no truth signal")
    a, b = _window(spec, scn, (0.0, scn.duration_s))
    m = s.span(a, b)
    te, ye = s.t_s[m], s.values[m]
    yt = np.interp(te, truth.t_s, truth.values)
    fc = abs(scn.final_force_cmd_n()) or 1.0
    if spec.kind == "estimate_bias":
        bias = float(np.mean(ye - yt)) / fc * 100
        lim, ok = _limits(spec, abs(bias), "min_pct", "max_pct")
        return Result(bias, "%", lim.replace("x", "|x|"), ok, f"over [{a:g}, {b:g}] s")
    # the lag that best lines the estimate up with the truth: for each lag, the least
    # squares fit est = a truth + b, so that a scale error (Ktn_rfob != Kt) or a bias
    # does not pull the alignment
    dt = sig.period_s
    lags = np.arange(0, min(len(te) // 4, round(0.05 / dt)) + 1)
    errs = fit_residuals(yt, ye, lags)
    lag = float(lags[int(np.argmin(errs))] * dt)
    return _checked(spec, ctx, lag, "s", f"least-squares alignment over [{a:g}, {b:g}] s",
                    "min_s", "max_s")


def _resonance_spec(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    _series(spec, sig)
    f_hz, peak = _resonance(sig, spec, scn)
    v, u = (f_hz, "Hz") if spec.kind == "resonance_frequency" else (peak, "")
    return _checked(spec, ctx, v, u, f"peak |H| {peak:.4g} at {f_hz:.4g} Hz "
                    f"({2 * math.pi * f_hz:.4g} rad/s)")


FAULT_STATE, ENABLED_STATE = drive_states()["FAULT"], drive_states()["ENABLED"]


def _fault_start_s(spec: SpecDef, scn: Scenario) -> float:
    """When the fault the spec speaks of began (or ended: ``reference = "end"``)."""
    if "from_s" in spec.params:
        return float(spec.params["from_s"])
    faults = [e for e in scn.events if e.kind in FAULT_KINDS]
    if "event" in spec.params:
        e = scn.events[int(spec.params["event"])]
    elif faults:
        e = faults[0]
    else:
        raise _UnsetError("no fault event in this scenario (give from_s)")
    if e.at_s is None:
        raise _UnsetError("the fault event fires on a condition: give from_s")
    end = spec.params.get("reference", "start") == "end"
    return e.at_s + (e.extra.get("duration_s", 0.0) if end else 0.0)


def _fault_reaction(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext
                    ) -> Result:
    """Ticks from the fault to the drive's first STATUS FAULT; every ACTUATION from then on
    (while FAULT) must carry i_ref 0, and the code must be the expected one."""
    k0 = scn.tick_of(_fault_start_s(spec, scn))
    max_ticks = int(spec.params["max_ticks"])
    lim = f"x <= {max_ticks} ticks"
    hit: tuple[int, dict[str, float]] | None = None
    for tick, v in ctx.status or []:
        if tick >= k0 and int(v["state"]) == FAULT_STATE:
            hit = (tick, v)
            break
    st, i_ref = sig.get("drive_state"), sig.get("i_ref_a")
    if hit is None and st is not None:  # no STATUS at hand (e.g. a trace): ACTUATION.state
        ticks = np.rint(st.t_s / sig.period_s).astype(int)
        idx = np.nonzero((ticks >= k0) & (st.values == FAULT_STATE))[0]
        if len(idx):
            hit = (int(ticks[idx[0]]), {"state": FAULT_STATE})
    if hit is None:
        raise _UnsetError(f"the drive never reported FAULT after tick {k0}")
    n = hit[0] - k0
    ok = n <= max_ticks
    detail = f"FAULT at tick {hit[0]} (fault at tick {k0})"
    if "fault_code" in hit[1]:
        name = fault_codes().get(int(hit[1]["fault_code"]), f"0x{int(hit[1]['fault_code']):02x}")
        detail += f", code {name}"
        if "fault_code" in spec.params and name != spec.params["fault_code"]:
            ok = False
            detail += f" (expected {spec.params['fault_code']})"
    if st is not None and i_ref is not None and len(st.values) == len(i_ref.values):
        bad = np.nonzero((st.values == FAULT_STATE) & (i_ref.values != 0.0))[0]
        if len(bad):
            ok = False
            detail += (f"; i_ref_a {i_ref.values[bad[0]]:.4g} A while FAULT at "
                       f"{st.t_s[bad[0]]:.4g} s")
    return Result(float(n), "ticks", lim, ok, detail)


def _recovered(spec: SpecDef, scn: Scenario, sig: RunSignals, ctx: EvalContext) -> Result:
    """Time from the clear (default: the last clear_fault event) back to ENABLED; with
    tolerance_pct, the true force must track the ideal again in window_s (default: the
    last quarter of the run)."""
    if "from_s" in spec.params:
        t0 = float(spec.params["from_s"])
    else:
        clears = [e.at_s for e in scn.events if e.kind == "clear_fault" and e.at_s is not None]
        if not clears:
            raise _UnsetError("no timed clear_fault event in this scenario (give from_s)")
        t0 = max(clears)
    st = sig.get("drive_state")
    if st is None:
        raise _UnsetError("no drive_state samples in this run")
    idx = np.nonzero((st.t_s >= t0 - 1e-12) & (st.values == ENABLED_STATE))[0]
    if not len(idx):
        raise _UnsetError(f"the drive was not ENABLED again after {t0:g} s")
    dt = float(st.t_s[idx[0]] - t0)
    max_s = float(spec.params["max_s"])
    ok = dt <= max_s
    detail = f"ENABLED at {st.t_s[idx[0]]:.4g} s"
    if st.values[-1] != ENABLED_STATE:
        ok = False
        detail += f", but state {int(st.values[-1])} at the end"
    if "tolerance_pct" in spec.params:
        a, b = _window(spec, scn, (scn.duration_s * 0.75, scn.duration_s))
        f = sig.get("force_true_n")
        w = f.window(a, b) if f is not None else np.array([])
        if not len(w):
            raise _UnsetError(f"no force_true_n samples in [{a:g}, {b:g}] s")
        ideal, tol = scn.ideal_force_n(), float(spec.params["tolerance_pct"])
        mean = float(np.mean(w))
        track = abs(mean - ideal) <= tol / 100 * abs(ideal)
        ok = ok and track
        detail += (f"; force_true_n {mean:.5g} N in [{a:g}, {b:g}] s vs ideal {ideal:.5g} N "
                   f"(±{tol:g} %){'' if track else ': not tracking'}")
    return Result(dt, "s", f"x <= {_fmt(max_s)} s", ok, detail)


# -- the registry: each kind's keys (required, optional), its measurement and check -----
_STEP = frozenset({"band_pct", "from_s", "expected", "max_s", "min_s", "relative_to",
                   "tolerance_pct"})
_RESONANCE = frozenset({"input", "window_s", "relative_to", "tolerance_pct", "min", "max"})


@dataclass(frozen=True)
class SpecKind:
    required: frozenset[str]
    optional: frozenset[str]
    measure: Callable[[SpecDef, Scenario, RunSignals, EvalContext], Result]
    default_signal: str = "i_ref_a"


def _kind(required: set[str], optional: set[str] | frozenset[str],
          measure: Callable[[SpecDef, Scenario, RunSignals, EvalContext], Result],
          default_signal: str = "i_ref_a") -> SpecKind:
    return SpecKind(frozenset(required), frozenset(optional), measure, default_signal)


SPEC_KINDS: dict[str, SpecKind] = {
    "steady_state": _kind({"signal", "window_s", "tolerance_pct"}, {"expected"}, _steady_state),
    "settling_time": _kind({"signal"}, _STEP, _step_time),
    "rise_time": _kind({"signal"}, _STEP, _step_time),
    "peak_time": _kind({"signal"}, _STEP, _step_time),
    "overshoot": _kind({"signal"}, {"max_pct", "min_pct", "from_s", "expected", "relative_to",
                                    "tolerance_pct"}, _overshoot),
    "stable": _kind({"signal"}, {"window_s", "max_ripple_pct"}, _stable),
    "oscillation_peaks": _kind({"signal"}, {"from_s", "expected", "band_pct", "max", "min"},
                               _oscillation),
    "decay_ratio": _kind({"signal"}, {"from_s", "expected", "max", "min"}, _oscillation),
    "growth_rate": _kind({"signal", "window_s"}, {"max", "min"}, _growth_rate),
    "envelope": _kind({"signal", "tolerance_pct"}, {"window_s"}, _envelope),
    "estimate_bias": _kind({"signal"}, {"truth", "window_s", "max_pct", "min_pct"}, _estimate),
    "estimate_lag": _kind({"signal"}, {"truth", "window_s", "max_s", "min_s"}, _estimate),
    "resonance_frequency": _kind({"signal"}, _RESONANCE, _resonance_spec),
    "resonance_peak": _kind({"signal"}, _RESONANCE, _resonance_spec),
    "timing": _kind(set(), {"max_late", "max_missing", "max_malformed", "max_stale"}, _timing),
    # faults: ticks from a fault event to STATUS FAULT (i_ref 0), and the way back
    "fault_reaction": _kind({"max_ticks"}, {"fault_code", "event", "reference", "from_s"},
                            _fault_reaction),
    "recovered": _kind({"max_s"}, {"from_s", "window_s", "tolerance_pct"}, _recovered),
    # wall-clock timing of the rig (signal latency_us): 99th percentile, misses per second
    "latency_p99": _kind({"max_us"}, set(), _latency, "latency_us"),
    "missed_per_s": _kind({"max"}, set(), _latency, "latency_us"),
}
SPEC_COMMON = frozenset({"name", "kind", "doc"})


def evaluate(spec: SpecDef, scn: Scenario, sig: RunSignals,
             ctx: EvalContext | None = None) -> Measurement:
    ctx = ctx or EvalContext()
    try:
        r = SPEC_KINDS[spec.kind].measure(spec, scn, sig, ctx)
    except _UnsetError as e:
        return Measurement(spec.name, spec.kind, spec.signal, None,
                           SIGNALS[spec.signal][1], "", UNSET, str(e))
    outcome = MEASURED if r.ok is None else PASS if r.ok else FAIL
    return Measurement(spec.name, spec.kind, spec.signal, r.value, r.unit, r.limit,
                       outcome, r.detail, r.predicted)


def evaluate_all(scn: Scenario, sig: RunSignals,
                 ctx: EvalContext | None = None) -> list[Measurement]:
    return [evaluate(s, scn, sig, ctx) for s in scn.specs]
