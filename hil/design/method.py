"""The design method on the sampled-data model (hil.design.batch):

- worst case over the ranges: corners, a scrambled Sobol sample and the centre, then a
  bounded local search (Nelder-Mead) from the worst sample of each figure;
- the design: a Sobol sample of the free parameters, Nelder-Mead from the best ones, both
  on a finite set of range points that grows by the worst case found for the current
  best design until that worst case is no worse than the set's (robust design by
  outer approximation);
- the stability boundary in Mn_rfob from the exact closed-loop poles (a scan, then
  bisection on the largest |z|), with eq. (13) beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from hil.analysis.model import ModelParams
from hil.analysis.paper import TABLE2
from hil.design import batch as bt
from hil.design.spec import FIRMWARE_FIELDS, DesignSpec

CHUNK = 800          # rows per batch: bounds the (rows x frequencies) arrays
SEARCH_POINTS = 1500  # step-response samples over the horizon while searching
FREQS_SEARCH = 1500


def paper_rule(spec: DesignSpec) -> dict[str, float]:
    """Section 5: Mn_dob = the nominal mass, Mn_rfob = 0.85 of it, the lead of eq. (21);
    a free parameter the rule does not name sits in the middle of its bounds."""
    d = {k: 0.5 * (lo + hi) for k, (lo, hi) in spec.free.items()}
    d.update(spec.fixed)
    d["mass_dob_kg"] = spec.nominal_mass_kg
    d["mass_rfob_kg"] = TABLE2["mass_rfob_ratio"] * spec.nominal_mass_kg
    d["lead_gain"], d["lead_corner_rad_per_s"] = TABLE2["lead_gain"], TABLE2["lead_corner"]
    return d


def full_design(spec: DesignSpec, free_values: dict[str, float]) -> dict[str, float]:
    d = dict(spec.fixed)
    d.update(free_values)
    return d


def _batch(spec: DesignSpec, designs: list[dict[str, float]], points: np.ndarray,
           names: list[str]) -> bt.Batch:
    """Every design at every point: rows d * P + p."""
    nd, npt = len(designs), len(points)
    nom = spec.nominal_point()
    col: dict[str, np.ndarray] = {}
    for k in spec.ranges:
        col[k] = np.full(npt, nom[k]) if k not in names else points[:, names.index(k)]
    scale = col["virtual_mass_kg"] / spec.nominal_mass_kg if spec.virtual else np.ones(npt)
    lead = "lead_gain" in designs[0]
    arr: dict[str, Any] = {
        "mass_kg": np.tile(col["mass_kg"], nd), "kt_n_per_a": np.tile(col["kt_n_per_a"], nd),
        "stiffness_n_per_m": np.tile(col["env_stiffness_n_per_m"], nd),
        "damping_n_s_per_m": np.tile(col["env_damping_n_s_per_m"], nd),
        "amp_bandwidth_hz": spec.amp_bandwidth_hz, "period_s": spec.period_s,
        "force_cmd_n": spec.force_cmd_n,
    }
    for fw, fld in FIRMWARE_FIELDS.items():
        if fw.startswith("lead") and not lead:
            arr[fld] = math.nan
            continue
        v = np.repeat([d[fw] for d in designs], npt)
        if fw in ("mass_dob_kg", "mass_rfob_kg"):
            v = v * np.tile(scale, nd)
        arr[fld] = v
    base = ModelParams(1.0, 1.0, 1.0, 1.0, 0.0, spec.period_s, 1, 1, 1, 1, 1, 1, 1)
    return bt.Batch.from_arrays(base, **arr)


@dataclass
class Figures:
    """Per row (design x point): the largest pole radius, the phase margins of the loops,
    the 2 % settling time (inf: unstable or not settled) and the overshoot."""

    radius: np.ndarray
    pm: dict[str, np.ndarray]
    settling_s: np.ndarray
    overshoot_pct: np.ndarray

    def worst_pm(self, loops: tuple[str, ...]) -> np.ndarray:
        pm = np.min(np.stack([self.pm[lp] for lp in loops]), axis=0)
        return np.where(self.radius < 1.0, pm, -np.inf)


def figures(b: bt.Batch, horizon_s: float, stride: int | None = None,
            n_freq: int = FREQS_SEARCH, loops: tuple[str, ...] = ("L1", "L2", "L3"),
            steps: bool = True) -> Figures:
    n = len(b)
    radius = np.empty(n)
    pm = {lp: np.empty(n) for lp in loops}
    st = np.full(n, np.inf)
    ov = np.full(n, np.inf)
    w = bt.frequency_grid(b.ts, n_freq)
    stride = stride or max(1, round(horizon_s / (SEARCH_POINTS * b.ts)))
    for i0 in range(0, n, CHUNK):
        sl = slice(i0, min(n, i0 + CHUNK))
        sub = bt.Batch({k: v[sl] for k, v in b.values.items()})
        radius[sl] = bt.max_pole_radius(sub)
        r = bt.responses(sub, w)
        for lp in loops:
            pm[lp][sl] = bt.phase_margins(r[lp], w)[0]
        if steps:
            ok = radius[sl] < 1.0
            if ok.any():
                idx = np.nonzero(ok)[0]
                s2 = bt.Batch({k: v[sl][idx] for k, v in b.values.items()})
                t, y = bt.step_responses(s2, horizon_s, stride)
                ref = s2.kt_n_per_a / s2.kt_rfob
                s_, o_ = bt.step_figures(t, y, ref)
                st[i0 + idx], ov[i0 + idx] = s_, o_
    return Figures(radius, pm, st, ov)


# -- scoring -----------------------------------------------------------------------------

@dataclass
class Worst:
    """Worst case of one design over a set of points (and where)."""

    radius: float
    pm_deg: float
    settling_s: float
    overshoot_pct: float
    at: dict[str, dict[str, float]] = field(default_factory=dict)  # figure -> point

    def to_dict(self) -> dict[str, Any]:
        return {"max_pole_radius": self.radius, "phase_margin_deg": _fin(self.pm_deg),
                "settling_s": _fin(self.settling_s), "overshoot_pct": _fin(self.overshoot_pct),
                "at": self.at}


def _fin(x: float) -> float | str:
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def violations(spec: DesignSpec, w: Worst) -> dict[str, float]:
    """How far each part of the requirement is missed (> 0), in its own unit."""
    rq = spec.requirement
    v = {"stability": max(0.0, w.radius - 1.0 + 1e-12)}
    if rq.phase_margin_deg is not None:
        v["phase_margin_deg"] = max(0.0, rq.phase_margin_deg - w.pm_deg)
    if rq.overshoot_pct is not None:
        v["overshoot_pct"] = max(0.0, w.overshoot_pct - rq.overshoot_pct)
    if rq.settling_s is not None:
        v["settling_s"] = max(0.0, w.settling_s - rq.settling_s)
    return v


def cost(spec: DesignSpec, w: Worst) -> float:
    """The objective plus penalties: unstable designs rank by their largest pole,
    stable ones by the objective plus the relative violations of the requirement."""
    if w.radius >= 1.0:
        return 1e3 + 1e4 * (w.radius - 1.0)
    rq = spec.requirement
    pen = 0.0
    if rq.phase_margin_deg is not None:
        pen += max(0.0, rq.phase_margin_deg - w.pm_deg) / rq.phase_margin_deg
    if rq.overshoot_pct is not None:
        pen += max(0.0, w.overshoot_pct - rq.overshoot_pct) / max(rq.overshoot_pct, 1.0)
    ts = min(w.settling_s, 2.0 * spec.horizon_s)
    if rq.settling_s is not None:
        pen += max(0.0, ts - rq.settling_s) / rq.settling_s
    if spec.objective == "settling":
        primary = ts / spec.horizon_s
    else:
        primary = -max(w.pm_deg, -180.0) / 90.0
    return primary + 10.0 * pen


def worst_of(spec: DesignSpec, f: Figures, rows: slice, points: np.ndarray,
             names: list[str]) -> Worst:
    loops = spec.requirement.loops
    r = f.radius[rows]
    pm = f.worst_pm(loops)[rows]
    st = np.where(r < 1.0, f.settling_s[rows], np.inf)
    ov = np.where(r < 1.0, f.overshoot_pct[rows], np.inf)

    def at(i: int) -> dict[str, float]:
        return {k: float(points[i, j]) for j, k in enumerate(names)}

    return Worst(float(r.max()), float(pm.min()), float(st.max()), float(ov.max()),
                 {"radius": at(int(r.argmax())), "phase_margin": at(int(pm.argmin())),
                  "settling": at(int(st.argmax())), "overshoot": at(int(ov.argmax()))})


def evaluate_designs(spec: DesignSpec, designs: list[dict[str, float]], points: np.ndarray,
                     names: list[str]) -> list[Worst]:
    lead_on = [d for d in designs if "lead_gain" in d]
    if lead_on and len(lead_on) != len(designs):
        return [evaluate_designs(spec, [d], points, names)[0] for d in designs]
    f = figures(_batch(spec, designs, points, names), spec.horizon_s,
                loops=spec.requirement.loops)
    npt = len(points)
    return [worst_of(spec, f, slice(i * npt, (i + 1) * npt), points, names)
            for i in range(len(designs))]


# -- the range ---------------------------------------------------------------------------

def range_names(spec: DesignSpec) -> list[str]:
    return spec.uncertain


def range_bounds(spec: DesignSpec) -> np.ndarray:
    return np.array([spec.ranges[k] for k in range_names(spec)]).reshape(-1, 2)


def range_sample(spec: DesignSpec, n_sobol: int, seed: int = 0, grid: int = 33) -> np.ndarray:
    """Corners, centre and a scrambled Sobol sample of the range (P, u)."""
    b = range_bounds(spec)
    u = len(b)
    if u == 0:
        return np.zeros((1, 0))
    corners = np.array(np.meshgrid(*[[0.0, 1.0]] * u, indexing="ij")).reshape(u, -1).T
    unit = [corners, np.full((1, u), 0.5)]
    if n_sobol:
        m = max(1, math.ceil(math.log2(n_sobol)))
        unit.append(qmc.Sobol(u, scramble=True, seed=seed).random_base2(m))
    if u == 1:  # one axis: an even grid sees the whole of it
        unit.append(np.linspace(0, 1, grid)[:, None])
    pts = np.concatenate(unit)
    return b[:, 0] + pts * (b[:, 1] - b[:, 0])


def worst_case(spec: DesignSpec, design: dict[str, float], n_sobol: int = 128,
               refine: bool = True, seed: int = 0) -> tuple[Worst, np.ndarray]:
    """The worst case of ``design`` over the ranges: a sample, then a bounded local search
    from the worst sample of each figure. Returns it and the points that were worst."""
    names = range_names(spec)
    pts = range_sample(spec, n_sobol, seed)
    w = evaluate_designs(spec, [design], pts, names)[0]
    if not names:
        return w, np.zeros((1, 0))
    if not refine:
        return w, np.array([[w.at[k][n] for n in names] for k in w.at])
    b = range_bounds(spec)
    span = b[:, 1] - b[:, 0]
    loops = spec.requirement.loops
    found = []
    for key, sign in (("phase_margin", 1.0), ("settling", -1.0), ("overshoot", -1.0),
                      ("radius", -1.0)):
        x0 = np.array([w.at[key][n] for n in names])

        def fun(u: np.ndarray, key: str = key, sign: float = sign) -> float:
            p = (b[:, 0] + np.clip(u, 0, 1) * span)[None, :]
            f = figures(_batch(spec, [design], p, names), spec.horizon_s, loops=loops,
                        steps=key in ("settling", "overshoot"))
            val = {"phase_margin": f.worst_pm(loops)[0], "settling": f.settling_s[0],
                   "overshoot": f.overshoot_pct[0], "radius": f.radius[0]}[key]
            if not math.isfinite(val):
                return -1e6 * sign if val > 0 else 1e6 * sign
            return sign * float(val)

        if key == "radius" and w.radius >= 1.0:
            found.append(x0)
            continue
        res = minimize(fun, (x0 - b[:, 0]) / span, method="Nelder-Mead",
                       bounds=[(0.0, 1.0)] * len(names),
                       options={"maxfev": 30 * len(names), "xatol": 1e-3, "fatol": 1e-6})
        found.append(b[:, 0] + np.clip(res.x, 0, 1) * span)
    extra = np.array(found)
    w2 = evaluate_designs(spec, [design], np.concatenate([pts, extra]), names)[0]
    return w2, np.concatenate([extra, np.array([[w.at[k][n] for n in names]
                                                for k in w.at])])


# -- the design ------------------------------------------------------------------------------

@dataclass
class DesignResult:
    design: dict[str, float]
    worst: Worst
    baseline: dict[str, float]
    baseline_worst: Worst
    feasible: bool
    violations: dict[str, float]
    first_failure: dict[str, Any] | None
    rounds: int
    evaluations: int
    points: np.ndarray


def _free_vector(spec: DesignSpec, u: np.ndarray) -> dict[str, float]:
    out = {}
    for j, (k, (lo, hi)) in enumerate(spec.free.items()):
        out[k] = lo + float(np.clip(u[j], 0.0, 1.0)) * (hi - lo)
    return full_design(spec, out)


def optimize(spec: DesignSpec, n_designs: int = 128, starts: int = 2, maxfev: int = 80,
             rounds: int = 3) -> DesignResult:
    names = range_names(spec)
    k = len(spec.free)
    pts = range_sample(spec, 8 if len(names) > 1 else 0, spec.seed, grid=9)
    sob = qmc.Sobol(k, scramble=True, seed=spec.seed).random_base2(
        math.ceil(math.log2(n_designs)))
    cands = [_free_vector(spec, u) for u in sob]
    base = paper_rule(spec)
    base_in = all(lo <= base[n] <= hi for n, (lo, hi) in spec.free.items())
    if base_in:  # the paper's rule is a start when the bounds allow it
        cands.append(base)
        sob = np.vstack([sob, [(base[n] - lo) / (hi - lo) for n, (lo, hi)
                               in spec.free.items()]])
    evals = 0
    best_u: np.ndarray | None = None
    all_w: list[Worst] = []
    for rnd in range(rounds):
        ws = evaluate_designs(spec, cands if best_u is None else
                              [_free_vector(spec, u) for u in sob], pts, names)
        evals += len(ws) * len(pts)
        all_w = ws
        order = np.argsort([cost(spec, w) for w in ws])
        tops = [sob[i] for i in order[:starts]]
        if best_u is not None:
            tops.insert(0, best_u)
        best, best_c = None, math.inf
        for u0 in tops:
            def fun(u: np.ndarray, pts: np.ndarray = pts) -> float:
                nonlocal evals
                evals += len(pts)
                return cost(spec, evaluate_designs(spec, [_free_vector(spec, u)], pts,
                                                   names)[0])
            res = minimize(fun, u0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * k,
                           options={"maxfev": maxfev, "xatol": 1e-3, "fatol": 1e-5})
            if res.fun < best_c:
                best, best_c = np.clip(res.x, 0, 1), float(res.fun)
        assert best is not None
        best_u = best
        design = _free_vector(spec, best_u)
        w_set = evaluate_designs(spec, [design], pts, names)[0]
        w_all, worst_pts = worst_case(spec, design, seed=spec.seed + rnd)
        if cost(spec, w_all) <= cost(spec, w_set) + 1e-6 or rnd == rounds - 1:
            break
        pts = np.unique(np.concatenate([pts, worst_pts]), axis=0)
    # what the drive gets: the table's six significant digits, and everything after is of it
    design = {k: float(f"{v:.6g}") for k, v in _free_vector(spec, best_u).items()}
    worst, _ = worst_case(spec, design, seed=spec.seed + 100)
    bworst, _ = worst_case(spec, base, seed=spec.seed + 100)
    viol = violations(spec, worst)
    feasible = all(v <= 0 for v in viol.values())
    first = None if feasible else first_failure(spec, all_w, viol, sob, pts)
    return DesignResult(design, worst, base, bworst, feasible, viol, first, rnd + 1, evals,
                        pts)


PARTS = ("stability", "phase_margin_deg", "overshoot_pct", "settling_s")


def first_failure(spec: DesignSpec, sample: list[Worst], viol: dict[str, float],
                  us: np.ndarray, pts: np.ndarray) -> dict[str, Any]:
    """Which part of the requirement fails first: the requirement's parts are added in the
    order stability, phase margin, overshoot, settling; the first one that no sampled
    design meets together with the ones before it is named. Its shortfall is then
    minimized over the free parameters (Nelder-Mead from the best sampled design, the
    earlier parts as penalties): what is left is how much it fails by at best."""
    rq = spec.requirement
    names = range_names(spec)
    ok = [True] * len(sample)
    before: list[str] = []
    for part in PARTS:
        if part not in viol:
            continue
        vals = [violations(spec, w)[part] for w in sample]
        meets = [o and v <= 0 for o, v in zip(ok, vals, strict=True)]
        if not any(meets):
            cand = [i for i, o in enumerate(ok) if o] or list(range(len(sample)))
            i0 = min(cand, key=lambda i: vals[i])

            def fun(u: np.ndarray, part: str = part) -> float:
                w = evaluate_designs(spec, [_free_vector(spec, u)], pts, names)[0]
                v = violations(spec, w)
                return v[part] + 1e3 * sum(v[p] for p in before)

            res = minimize(fun, us[i0], method="Nelder-Mead",
                           bounds=[(0.0, 1.0)] * us.shape[1],
                           options={"maxfev": 60, "xatol": 1e-4, "fatol": 1e-6})
            short = min(float(res.fun), vals[i0])
            req = {"stability": 1.0, "phase_margin_deg": rq.phase_margin_deg,
                   "overshoot_pct": rq.overshoot_pct, "settling_s": rq.settling_s}[part]
            return {"part": part, "required": req, "shortfall": short,
                    "optimized_design_shortfall": viol[part]}
        ok = meets
        before.append(part)
    worst_part = max(viol, key=lambda p: viol[p])
    return {"part": worst_part, "required": None, "shortfall": viol[worst_part],
            "optimized_design_shortfall": viol[worst_part]}


# -- the stability boundary in Mn_rfob -------------------------------------------------------

def mass_rfob_boundary(spec: DesignSpec, design: dict[str, float], points: np.ndarray,
                       names: list[str], n_scan: int = 40, iters: int = 40
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Per point: the smallest value of the table's mass_rfob_kg above 0 where the closed
    loop turns unstable (nan if unstable at 0 or stable up to 3x eq. 13), and eq. (13)'s
    limit in the same terms."""
    npt = len(points)
    nom = spec.nominal_point()
    col = {k: (points[:, names.index(k)] if k in names else np.full(npt, nom[k]))
           for k in spec.ranges}
    scale = col["virtual_mass_kg"] / spec.nominal_mass_kg if spec.virtual else np.ones(npt)
    eq13 = (1.0 / design["force_gain_per_kg"] + design["kt_rfob_n_per_a"] / col["kt_n_per_a"]
            * col["mass_kg"]) / scale
    hi = 3.0 * eq13

    def unstable(m: np.ndarray) -> np.ndarray:
        ds = [dict(design, mass_rfob_kg=float(x)) for x in m]
        return bt.max_pole_radius(_batch_pairs(spec, ds, points, names)) >= 1.0

    grid = np.linspace(0.0, 1.0, n_scan + 1)
    lo = np.full(npt, np.nan)
    up = np.full(npt, np.nan)
    prev = unstable(np.zeros(npt))
    first = np.full(npt, -1)
    for j, g in enumerate(grid[1:], 1):
        cur = unstable(g * hi)
        hit = (~prev) & cur & (first < 0)
        first[hit] = j
        prev = cur
    found = first > 0
    lo[found] = grid[first[found] - 1] * hi[found]
    up[found] = grid[first[found]] * hi[found]
    start_unstable = unstable(np.zeros(npt))
    found &= ~start_unstable
    for _ in range(iters):
        mid = 0.5 * (lo + up)
        u = unstable(np.where(found, mid, 0.0))
        lo = np.where(found & ~u, mid, lo)
        up = np.where(found & u, mid, up)
    return np.where(found, 0.5 * (lo + up), np.nan), eq13


def _batch_pairs(spec: DesignSpec, designs: list[dict[str, float]], points: np.ndarray,
                 names: list[str]) -> bt.Batch:
    """Design i at point i."""
    parts = [_batch(spec, [d], points[i:i + 1], names) for i, d in enumerate(designs)]
    return bt.Batch({k: np.concatenate([p.values[k] for p in parts]) for k in parts[0].values})
