"""What `hil design` writes: the firmware parameter table, a scenario at the nominal point,
a Monte Carlo sweep over the ranges, the worst cases as a HIL suite, the report (terminal,
JSON, HTML with figures)."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hil.design import batch as bt
from hil.design.method import (
    DesignResult,
    Worst,
    _batch,
    figures,
    mass_rfob_boundary,
    range_names,
    range_sample,
)
from hil.design.spec import DesignSpec

# the model's firmware parameters, in the order of protocols/params.toml
TABLE_ORDER = ("period_s", "kt_dob_n_per_a", "mass_dob_kg", "kt_rfob_n_per_a", "mass_rfob_kg",
               "g_dob_rad_per_s", "g_rfob_rad_per_s", "force_gain_per_kg", "lead_enabled",
               "lead_gain", "lead_corner_rad_per_s")
PLANT_SCENARIO = {"mass_kg": "mass_kg", "kt_n_per_a": "kt_n_per_a",
                  "env_stiffness_n_per_m": "env_stiffness_n_per_m",
                  "env_damping_n_s_per_m": "env_damping_n_s_per_m"}


def table(spec: DesignSpec, design: dict[str, float]) -> dict[str, float]:
    """The firmware's values (at the nominal mass), every one inside params.toml's range."""
    from protocols import load_params

    defs = load_params()
    out: dict[str, float] = {}
    for k in TABLE_ORDER:
        if k == "lead_enabled":
            out[k] = 1 if spec.lead else 0
        elif k in design and (spec.lead or not k.startswith("lead")):
            out[k] = float(f"{design[k]:.6g}")
        else:
            continue
        problem = defs[k].check(out[k])
        if problem:  # the bounds are checked on load: a value outside is a bug here
            raise AssertionError(f"{k}: {problem}")
    return out


def params_text(spec: DesignSpec, design: dict[str, float], title: str) -> str:
    from protocols import load_params

    defs = load_params()
    lines = [f"# {title}", f"# from {spec.path.name}; `forcehil-fw --params FILE`, or "
             "`hil param set NAME=VALUE ...` on a drive", ""]
    for k, v in table(spec, design).items():
        unit = defs[k].unit
        val = str(int(v)) if defs[k].kind == "int" else repr(v)
        lines.append(f"{k} = {val}" + (f"  # {unit}" if unit else ""))
    return "\n".join(lines) + "\n"


def _toml(v: float) -> str:
    return repr(float(v)) if not float(v).is_integer() or abs(v) >= 1e16 else f"{v:.1f}"


def _firmware_lines(spec: DesignSpec, design: dict[str, float]) -> list[str]:
    out = []
    for k, v in table(spec, design).items():
        out.append(f"{k} = {int(v)}" if k == "lead_enabled" else f"{k} = {_toml(v)}")
    return out


def _plant_lines(spec: DesignSpec, point: dict[str, float]) -> list[str]:
    lines = []
    for k in PLANT_SCENARIO:
        lines.append(f"{k} = {_toml(point[k])}")
    lines.append(f"amp_bandwidth_hz = {_toml(spec.amp_bandwidth_hz)}")
    lines.append("amp_current_limit_a = 10.0")
    return lines


def _firmware_at(spec: DesignSpec, design: dict[str, float], point: dict[str, float]
                 ) -> dict[str, float]:
    """The drive's values at a range point (the nominal masses follow a virtual mass)."""
    d = dict(design)
    if spec.virtual:
        s = point["virtual_mass_kg"] / spec.nominal_mass_kg
        d["mass_dob_kg"] *= s
        d["mass_rfob_kg"] *= s
    return d


EDGE_PCT = 0.25  # an extremum this close to the 2 % band's edge makes settling ill-posed


def predicted_step(spec: DesignSpec, design: dict[str, float], point: dict[str, float]
                   ) -> tuple[float, float, float]:
    """(settling s, overshoot %, distance of an extremum to the band's edge in %)."""
    names = list(point)
    b = _batch(spec, [design], np.array([[point[k] for k in names]]), names)
    t, y = bt.step_responses(b, spec.horizon_s, 1)
    ref = b.kt_n_per_a / b.kt_rfob
    st, ov = bt.step_figures(t, y, ref)
    return float(st[0]), float(ov[0]), float(bt.band_edge_distance(y, ref)[0])


def scenario_text(spec: DesignSpec, design: dict[str, float], name: str,
                  point: dict[str, float], what: str, duration_s: float,
                  worst_settling_s: float) -> str:
    """A force step at ``point``: the requirement's figures as absolute specs and the
    sampled-data prediction as relative ones (within the paper suites' 3 %). An overshoot
    predicted below 1 % is compared in points (+0.5): 3 % of almost nothing is the
    encoder's and float32's noise. Where an extremum of the predicted response lies within
    EDGE_PCT of the band's edge, settling is held to the design's worst case instead."""
    rq = spec.requirement
    _, ov, edge = predicted_step(spec, design, point)
    if edge >= EDGE_PCT:
        st_spec = ['relative_to = "predicted"', "tolerance_pct = 3.0"]
    else:
        st_spec = [f"max_s = {worst_settling_s + 2 * spec.period_s:.6g}",
                   f'doc = "an extremum lies {edge:.3g} % from the band edge: settling is '
                   'ill-posed here, held to the worst case over the range"']
    if ov >= 1.0:
        ov_spec = ['relative_to = "predicted"', "tolerance_pct = 3.0"]
    else:
        ov_spec = [f"max_pct = {ov + 0.5:.4g}",
                   f'doc = "predicted {ov:.3g} %: below 1 %, compared in points"']
    win = [round(0.85 * duration_s, 6), duration_s]
    lines = [f"# {what}", f"# written by `hil design {spec.path.name}`", "",
             "[scenario]", f'name = "{name}"', f'description = "{what}"',
             f"duration_s = {_toml(duration_s)}", "", "[plant]", *_plant_lines(spec, point),
             "", "[firmware]", *_firmware_lines(spec, _firmware_at(spec, design, point)),
             "telemetry_decimation = 10", "",
             "[[events]]", "at_s = 0.0", 'kind = "enable"', "",
             "[[events]]", "at_s = 0.0", 'kind = "force"',
             f"force_cmd_n = {_toml(spec.force_cmd_n)}", "",
             "[[specs]]", 'name = "steady_state"', 'kind = "steady_state"',
             'signal = "force_true_n"', f"window_s = [{win[0]}, {win[1]}]",
             'expected = "ideal"', "tolerance_pct = 0.5", "",
             "[[specs]]", 'name = "settling"', 'kind = "settling_time"',
             'signal = "force_true_n"', 'expected = "ideal"', *st_spec, "",
             "[[specs]]", 'name = "overshoot"', 'kind = "overshoot"', 'signal = "force_true_n"',
             'expected = "ideal"', *ov_spec, "",
             "[[specs]]", 'name = "envelope"', 'kind = "envelope"', 'signal = "force_true_n"',
             "tolerance_pct = 2.0"]
    if rq.settling_s is not None:
        lines += ["", "[[specs]]", 'name = "settling_required"', 'kind = "settling_time"',
                  'signal = "force_true_n"', 'expected = "ideal"',
                  f"max_s = {_toml(rq.settling_s)}"]
    if rq.overshoot_pct is not None:
        lines += ["", "[[specs]]", 'name = "overshoot_required"', 'kind = "overshoot"',
                  'signal = "force_true_n"', 'expected = "ideal"',
                  f"max_pct = {_toml(rq.overshoot_pct)}"]
    return "\n".join(lines) + "\n"


def sweep_text(spec: DesignSpec, design: dict[str, float], base_file: str) -> str:
    """A Monte Carlo over the ranges with the requirement's figures as absolute specs (no
    prediction per case: a SIL case is then only the run and its measurements)."""
    rq = spec.requirement
    dur = spec.horizon_s
    win = [round(0.85 * dur, 6), dur]
    lines = [f"# Monte Carlo over the ranges of {spec.path.name} (uniform, seeded):",
             f"# `hil sweep FILE --mode sil --out DIR` ({spec.mc_cases} cases)", "",
             "[scenario]", f'base = "{base_file}"', f'name = "{spec.name}_mc"',
             f'description = "{spec.name}: the design over its ranges"', "",
             "[[specs]]", 'name = "steady_state"', 'kind = "steady_state"',
             'signal = "force_true_n"', f"window_s = [{win[0]}, {win[1]}]",
             'expected = "ideal"', "tolerance_pct = 0.5", "",
             "[[specs]]", 'name = "settling"', 'kind = "settling_time"',
             'signal = "force_true_n"', 'expected = "ideal"',
             f"max_s = {_toml(rq.settling_s if rq.settling_s is not None else 0.9 * dur)}",
             "", "[[specs]]", 'name = "overshoot"', 'kind = "overshoot"',
             'signal = "force_true_n"', 'expected = "ideal"',
             f"max_pct = {_toml(rq.overshoot_pct if rq.overshoot_pct is not None else 100.0)}",
             "", "[sweep]", 'kind = "monte_carlo"', f"cases = {spec.mc_cases}",
             f"seed = {spec.seed}", "parallel = 2"]
    for k in range_names(spec):
        lo, hi = spec.ranges[k]
        if k == "virtual_mass_kg":
            s_lo, s_hi = lo / spec.nominal_mass_kg, hi / spec.nominal_mass_kg
            md, mr = design["mass_dob_kg"], design["mass_rfob_kg"]
            lines += ["", "[[sweep.params]]  # the virtual mass: Mn_dob and Mn_rfob follow it",
                      'key = "firmware.mass_dob_kg"', f"low = {_toml(md * s_lo)}",
                      f"high = {_toml(md * s_hi)}", "", "[[sweep.params]]",
                      'key = "firmware.mass_rfob_kg"', 'follows = "firmware.mass_dob_kg"',
                      f"ratio = {mr / md!r}"]
        else:
            lines += ["", "[[sweep.params]]", f'key = "plant.{k}"', f"low = {_toml(lo)}",
                      f"high = {_toml(hi)}"]
    return "\n".join(lines) + "\n"


def worst_points(spec: DesignSpec, w: Worst) -> dict[str, dict[str, float]]:
    """The distinct worst-case points (phase margin, settling, overshoot) as full points."""
    out: dict[str, dict[str, float]] = {}
    seen: list[dict[str, float]] = []
    for key in ("settling", "phase_margin", "overshoot"):
        p = dict(spec.nominal_point())
        p.update(w.at[key])
        if any(all(abs(p[k] - q[k]) <= 1e-9 * max(1.0, abs(q[k])) for k in p) for q in seen):
            continue
        seen.append(p)
        out[key] = p
    return out


def write_files(spec: DesignSpec, res: DesignResult, out: Path) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    files["params"] = out / "design.params"
    files["params"].write_text(params_text(spec, res.design, f"{spec.name}: the design"))
    files["baseline_params"] = out / "paper_rule.params"
    files["baseline_params"].write_text(params_text(spec, res.baseline,
                                                    f"{spec.name}: the paper's rule"))
    nom = spec.nominal_point()
    files["scenario"] = out / "design_nominal.toml"
    files["scenario"].write_text(scenario_text(
        spec, res.design, f"{spec.name}_design_nominal", nom,
        f"{spec.name}: the design at the middle of the ranges", spec.horizon_s,
        res.worst.settling_s))
    if range_names(spec):  # a fixed plant has nothing to sweep: the scenario is the check
        files["sweep"] = out / "design_sweep.toml"
        files["sweep"].write_text(sweep_text(spec, res.design, files["scenario"].name))
    # the worst cases of both as a HIL suite: predicted against measured
    wdir = out / "worst"
    wdir.mkdir(exist_ok=True)
    names = []
    for who, design, w in (("design", res.design, res.worst),
                           ("paper", res.baseline, res.baseline_worst)):
        # 2.5 times the worst settling: the step and its steady state, no more (HIL in
        # the VM runs 15-30 times slower than real time)
        dur = min(spec.horizon_s, max(0.5, round(2.5 * w.settling_s, 1))) \
            if math.isfinite(w.settling_s) else spec.horizon_s
        for key, p in worst_points(spec, w).items():
            n = f"{who}_worst_{key}"
            (wdir / f"{n}.toml").write_text(scenario_text(
                spec, design, f"{spec.name}_{n}", p,
                f"{spec.name}: the {'design' if who == 'design' else 'paper rule'} at its "
                f"worst {key.replace('_', ' ')}: " + ", ".join(
                    f"{k} = {v:.4g}" for k, v in w.at[key].items()), dur, w.settling_s))
            names.append(f"{n}.toml")
    (wdir / "suite.toml").write_text(
        f"# the worst cases of `hil design {spec.path.name}` as HIL runs\n\n[suite]\n"
        f'name = "{spec.name}_worst"\ndescription = "worst cases of the design and of the '
        "paper's rule, predicted against measured\"\nscenarios = [\n"
        + "".join(f'    "{n}",\n' for n in names) + "]\n")
    files["worst_suite"] = wdir / "suite.toml"
    return files


# -- figures over the range ----------------------------------------------------------------

def envelope(spec: DesignSpec, design: dict[str, float], n: int = 48, stride: int = 2
             ) -> dict[str, np.ndarray]:
    """Step responses over a range sample (normalized by the ideal force): min, max,
    the nominal point's, and the per-point settling and overshoot."""
    names = range_names(spec)
    pts = range_sample(spec, n, seed=spec.seed + 7)
    nom = spec.nominal_point()
    pts = np.vstack([pts, [[nom[k] for k in names]]]) if names else pts
    b = _batch(spec, [design], pts, names)
    ok = bt.max_pole_radius(b) < 1.0
    t, y = bt.step_responses(bt.Batch({k: v[ok] for k, v in b.values.items()}),
                             spec.horizon_s, stride)
    ref = (b.kt_n_per_a / b.kt_rfob)[ok]
    yn = y / ref[:, None]
    return {"t": t, "lo": yn.min(axis=0), "hi": yn.max(axis=0), "nominal": yn[-1],
            "unstable": np.count_nonzero(~ok), "n": len(pts)}


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def _plt():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def stability_map(spec: DesignSpec, res: DesignResult, path: Path, n: int = 70) -> Path:
    """Largest |z| of the closed loop over (mass axis, the table's Mn_rfob), the other
    parameters as designed and the rest of the range at its middle; eq. (13) beside it."""
    plt = _plt()
    mkey = "virtual_mass_kg" if spec.virtual else "mass_kg"
    lo, hi = spec.ranges[mkey]
    span = max(hi - lo, 0.2 * lo)
    ms = np.linspace(max(1e-3, lo - 0.3 * span), hi + 0.3 * span, n)
    names = [mkey]
    pts = ms[:, None]
    bnd, eq13 = mass_rfob_boundary(spec, res.design, pts, names)
    top = 1.4 * float(np.nanmax(np.concatenate([bnd, eq13])))
    mr = np.linspace(0.0, top, n)
    grid = []
    for m in mr:
        d = dict(res.design, mass_rfob_kg=float(m))
        grid.append(d)
    b = _batch(spec, grid, pts, names)
    rad = bt.max_pole_radius(b).reshape(n, n)  # [mass_rfob, mass]
    fig, ax = plt.subplots(figsize=(8, 5.5))
    pc = ax.pcolormesh(ms, mr, np.log10(np.clip(rad, 1e-3, None)) / spec.period_s,
                       shading="auto", cmap="RdBu_r", vmin=-40, vmax=40)
    fig.colorbar(pc, ax=ax, label="largest growth rate ln|z|/Ts [1/s] (blue: stable)")
    ax.plot(ms, bnd, "k-", lw=2, label="exact boundary (sampled-data poles)")
    ax.plot(ms, eq13, "k--", lw=1.5, label="eq. (13): 1/Cf + (Ktn_rfob/Kt) M")
    ax.axvspan(lo, hi, color="0.5", alpha=0.15, label="range")
    ax.axhline(res.design["mass_rfob_kg"], color="g", lw=1.5, label="design Mn_rfob")
    ax.axhline(res.baseline["mass_rfob_kg"], color="m", lw=1.5, ls=":",
               label="paper's rule Mn_rfob")
    ax.set(xlabel=("virtual mass Mv" if spec.virtual else "true mass M") + " [kg]",
           ylabel="Mn_rfob at the nominal mass [kg]" if spec.virtual else "Mn_rfob [kg]",
           title=f"{spec.name}: stability in Mn_rfob (other parameters as designed)")
    ax.legend(fontsize=7, loc="upper left")
    return _save(fig, path)


def margins_plot(spec: DesignSpec, res: DesignResult, path: Path) -> Path:
    plt = _plt()
    names = range_names(spec)
    mkey = "virtual_mass_kg" if spec.virtual else "mass_kg"
    pts = range_sample(spec, 128, seed=spec.seed + 3)
    xs = pts[:, names.index(mkey)] if mkey in names else np.full(len(pts),
                                                                  spec.nominal_point()[mkey])
    fig, axs = plt.subplots(1, 3, figsize=(12, 4))
    for who, d, c in (("design", res.design, "g"), ("paper's rule", res.baseline, "m")):
        f = figures(_batch(spec, [d], pts, names), spec.horizon_s,
                    loops=spec.requirement.loops)
        axs[0].plot(xs, f.worst_pm(spec.requirement.loops), ".", color=c, label=who)
        axs[1].plot(xs, f.settling_s, ".", color=c, label=who)
        axs[2].plot(xs, f.overshoot_pct, ".", color=c, label=who)
    rq = spec.requirement
    for ax, lim, lab in ((axs[0], rq.phase_margin_deg, "phase margin " + "/".join(rq.loops)
                          + " [deg]"), (axs[1], rq.settling_s, "2 % settling [s]"),
                         (axs[2], rq.overshoot_pct, "overshoot [%]")):
        if lim is not None:
            ax.axhline(lim, color="r", lw=1, ls="--", label="requirement")
        ax.set(xlabel=mkey, ylabel=lab)
        ax.grid(True, alpha=0.3)
    axs[0].legend(fontsize=7)
    fig.suptitle(f"{spec.name}: figures over a sample of the range (other axes spread)")
    return _save(fig, path)


def envelope_plot(spec: DesignSpec, res: DesignResult, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4.8))
    for who, d, c in (("design", res.design, "g"), ("paper's rule", res.baseline, "m")):
        e = envelope(spec, d)
        ax.fill_between(e["t"], e["lo"], e["hi"], color=c, alpha=0.25,
                        label=f"{who}: envelope over {e['n']} range points")
        ax.plot(e["t"], e["nominal"], color=c, lw=1.2, label=f"{who}: middle of the range")
    for f in (0.98, 1.02):
        ax.axhline(f, color="k", lw=0.5, ls=":")
    ax.axhline(1.0, color="k", lw=0.6)
    if spec.requirement.settling_s is not None:
        ax.axvline(spec.requirement.settling_s, color="r", lw=1, ls="--",
                   label="settling requirement")
    ax.set(xlabel="t [s]", ylabel="F_res / ((Kt/Ktn_rfob) F_cmd)",
           title=f"{spec.name}: step responses over the range (sampled-data model)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


# -- the report ----------------------------------------------------------------------------

def _f(x: Any, fmt: str = ".4g") -> str:
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    if not math.isfinite(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:{fmt}}"


def _where(p: dict[str, float]) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in p.items()) or "(fixed plant)"


def report_rows(spec: DesignSpec, res: DesignResult) -> list[tuple[str, str, str, str]]:
    rq = spec.requirement
    loops = "/".join(rq.loops)
    d, b = res.worst, res.baseline_worst
    rows = [("worst phase margin " + loops + " [deg]", _f(d.pm_deg), _f(b.pm_deg),
             _f(rq.phase_margin_deg, "g") if rq.phase_margin_deg is not None else "-"),
            ("worst 2 % settling [s]", _f(d.settling_s), _f(b.settling_s),
             _f(rq.settling_s, "g") if rq.settling_s is not None else "-"),
            ("worst overshoot [%]", _f(d.overshoot_pct), _f(b.overshoot_pct),
             _f(rq.overshoot_pct, "g") if rq.overshoot_pct is not None else "-"),
            ("largest |z|", f"{d.radius:.6f}", f"{b.radius:.6f}", "< 1")]
    for k in ("mass_dob_kg", "mass_rfob_kg", "lead_gain", "lead_corner_rad_per_s",
              *[n for n in spec.free if n not in ("mass_dob_kg", "mass_rfob_kg", "lead_gain",
                                                  "lead_corner_rad_per_s")]):
        if k in res.design:
            how = "fixed"
            if k in spec.free:  # a bound the design sits on is one to widen, if allowed
                lo, hi = spec.free[k]
                tol = 1e-4 * (hi - lo)
                how = "free, at its low bound" if res.design[k] <= lo + tol else (
                    "free, at its high bound" if res.design[k] >= hi - tol else "free")
            rows.append((k, _f(res.design[k], ".5g"), _f(res.baseline.get(k), ".5g"), how))
    return rows


def format_report(spec: DesignSpec, res: DesignResult, summary: dict[str, Any]) -> str:
    rows = report_rows(spec, res)
    head = ("", "design", "paper's rule", "requirement")
    w = [max(len(r[i]) for r in [*rows, head]) for i in range(4)]
    lines = [f"hil design {spec.path.name}: {spec.description or spec.name}",
             "  ".join(h.ljust(w[i]) if i == 0 else h.rjust(w[i]) for i, h in enumerate(head)),
             "-" * (sum(w) + 6)]
    lines += ["  ".join(c.ljust(w[i]) if i == 0 else c.rjust(w[i]) for i, c in enumerate(r))
              for r in rows]
    lines.append("")
    for who, wst in (("design", res.worst), ("paper's rule", res.baseline_worst)):
        lines.append(f"worst cases of the {who}: phase margin at {_where(wst.at['phase_margin'])};"
                     f" settling at {_where(wst.at['settling'])}")
    bd = summary["boundary"]
    lines.append("")
    lines.append(f"stability boundary in Mn_rfob over the range (the other parameters as "
                 f"designed): {_f(bd['exact_kg'], '.6g')} kg at {_where(bd['at'])}; eq. (13) "
                 f"there: {_f(bd['eq13_kg'], '.6g')} kg ({_f(bd['gap_pct'], '+.2f')} %: "
                 "necessary, not sufficient)")
    lines.append("")
    if res.feasible:
        lines.append("the design meets the requirement over the whole range")
    else:
        ff = res.first_failure or {}
        lines.append(f"NO design found meets the requirement: {ff.get('part')} fails first, "
                     f"short by {_f(ff.get('shortfall'))} at best "
                     f"(required {_f(ff.get('required'))}); the design shown misses "
                     + ", ".join(f"{k} by {_f(v)}" for k, v in res.violations.items() if v > 0))
    lines.append(f"search: {res.rounds} round(s), {res.evaluations} closed-loop evaluations, "
                 f"{len(res.points)} range points in the final set")
    return "\n".join(lines)


def write_html(spec: DesignSpec, res: DesignResult, summary: dict[str, Any], out: Path,
               pngs: dict[str, Path], text: str) -> Path:
    rows = report_rows(spec, res)
    body = ["<table><tr><th></th><th>design</th><th>paper's rule</th><th>requirement</th></tr>"]
    body += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows]
    body.append("</table>")
    imgs = "".join(f'<h2>{html.escape(k.replace("_", " "))}</h2><img src="{p.name}">'
                   for k, p in pngs.items())
    files = "".join(f'<li><a href="{p.name if p.parent == out else p.relative_to(out)}">'
                    f"{html.escape(k)}</a></li>" for k, p in summary["files"].items())
    doc = (f"<!doctype html><html><head><meta charset='utf-8'><title>design {spec.name}</title>"
           "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
           "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}"
           "pre{background:#f6f6f6;padding:8px}</style></head><body>"
           f"<h1>hil design: {html.escape(spec.name)}</h1>{''.join(body)}"
           f"<pre>{html.escape(text)}</pre>{imgs}<h2>files</h2><ul>{files}</ul>"
           "</body></html>")
    path = out / "report.html"
    path.write_text(doc)
    return path


def summary_dict(spec: DesignSpec, res: DesignResult) -> dict[str, Any]:
    names = range_names(spec)
    pts = range_sample(spec, 32, seed=spec.seed + 11)
    bnd, eq13 = mass_rfob_boundary(spec, res.design, pts, names)
    i = int(np.nanargmin(bnd)) if np.isfinite(bnd).any() else 0
    exact = float(bnd[i]) if np.isfinite(bnd[i]) else None
    return {
        "spec": str(spec.path), "name": spec.name, "feasible": res.feasible,
        "design": res.design, "design_worst": res.worst.to_dict(),
        "paper_rule": res.baseline, "paper_rule_worst": res.baseline_worst.to_dict(),
        "violations": res.violations, "first_failure": res.first_failure,
        "table": table(spec, res.design),
        "boundary": {"exact_kg": exact, "eq13_kg": float(eq13[i]),
                     "gap_pct": None if exact is None else (exact - eq13[i]) / eq13[i] * 100,
                     "at": {k: float(pts[i, j]) for j, k in enumerate(names)}},
        "rounds": res.rounds, "evaluations": res.evaluations,
    }


def dump(summary: dict[str, Any], path: Path) -> None:
    def clean(x: Any) -> Any:
        if isinstance(x, float) and not math.isfinite(x):
            return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        if isinstance(x, Path):
            return str(x)
        return x
    path.write_text(json.dumps(clean(summary), indent=1) + "\n")
