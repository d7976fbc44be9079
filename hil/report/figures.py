"""The report's figures, redrawn from the HIL traces with the model's prediction overlaid.

Which figures a suite gets follows from what its runs contain, not from its name:

- force steps (Figs. 5-7): one figure per Ktn_rfob/Kt, one colour per Mn_rfob/M; the true
  reaction force solid, the RFOB estimate dotted, the predicted step response dashed;
- force steps whose runs differ in the phase-lead filter (Table 2, Figs. 13-15): one
  figure per virtual mass, force and position, compensated against plain;
- force chirps (Fig. 8): measured |F_res/F_cmd| with the predicted magnitude, all runs
  in one figure;
- a stability-boundary search in suite.json: growth rate against Mn_rfob.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.report.data import CHIRP, STEP, RunData, SuiteData

PAPER_STEP_FIGS = {0.8: 5, 1.0: 6, 1.2: 7}  # Ktn_rfob/Kt -> figure of the paper
STYLE_NOTE = "solid: true reaction force (plant); dotted: RFOB estimate; dashed: prediction"


@dataclass
class Figure:
    name: str
    path: Path
    title: str
    caption: str = ""


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # no display on CI machines or inside the VM
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, out_dir: Path, name: str, title: str, caption: str) -> Figure:
    path = out_dir / f"report-{name}.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return Figure(name, path, title, caption)


def _groups(runs: Iterable[RunData], key: Callable[[RunData], Any]) -> dict[Any, list[RunData]]:
    out: dict[Any, list[RunData]] = {}
    for r in runs:
        out.setdefault(key(r), []).append(r)
    return out


def _sort_key(v: Any) -> tuple[int, Any]:
    return (1, 0) if v is None else (0, v)


def _ratio_label(r: RunData) -> str:
    return r.name if r.mn_ratio is None else f"Mn_rfob/M = {r.mn_ratio:g}"


def _plot_step_run(ax: Any, r: RunData, color: str, label: str, signal: str = "force_true_n",
                   estimate: str | None = "force_hat_n", prediction: bool = True) -> None:
    sig = r.signals
    assert sig is not None
    s = sig.get(signal)
    if s is not None:
        ax.plot(s.t_s, s.values, color=color, lw=1.4, label=label)
    e = sig.get(estimate) if estimate else None
    if e is not None:
        ax.plot(e.t_s, e.values, color=color, lw=0.9, ls=":", alpha=0.9)
    step = (r.prediction or {}).get("step") if prediction else None
    if step and step.get("t_s"):
        ax.plot(step["t_s"], step["force_n"], color=color, lw=1.0, ls="--", alpha=0.8)


def step_figures(runs: list[RunData], out_dir: Path) -> list[Figure]:
    steps = [r for r in runs if r.kind == STEP and r.signals is not None]
    if not steps:
        return []
    if len({r.lead for r in steps}) > 1:
        return table2_figures(steps, out_dir)
    plt = _plt()
    figs = []
    groups = _groups(steps, lambda r: r.ktn_ratio)
    paper = set(groups) <= set(PAPER_STEP_FIGS)
    for ktn in sorted(groups, key=_sort_key):
        rs = sorted(groups[ktn], key=lambda r: _sort_key(r.mn_ratio))
        fig, ax = plt.subplots(figsize=(7.5, 4.2))
        for i, r in enumerate(rs):
            _plot_step_run(ax, r, f"C{i}", _ratio_label(r))
        head = "force step" if ktn is None else f"Ktn_rfob/Kt = {ktn:g}"
        if paper and ktn is not None:
            head += f" (paper Fig. {PAPER_STEP_FIGS[ktn]})"
        ax.set(title=head, xlabel="time [s]", ylabel="reaction force [N]")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        name = "step" if ktn is None else f"step-ktn{ktn:g}"
        figs.append(_save(fig, out_dir, name, head, STYLE_NOTE))
    return figs


def _virtual_mass(r: RunData) -> float | None:
    v = r.firmware.get("mass_dob_kg")
    return None if v is None else round(float(v), 3)


def table2_figures(runs: list[RunData], out_dir: Path) -> list[Figure]:
    """Per virtual mass Mv (= Mn_dob): force and position, with lead against without."""
    plt = _plt()
    figs = []
    groups = _groups(runs, _virtual_mass)
    for n, mv in enumerate(sorted(groups, key=lambda v: _sort_key(None if v is None else -v))):
        fig, (ax_f, ax_x) = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True)
        for r in sorted(groups[mv], key=lambda r: not r.lead):
            color = "C0" if r.lead else "C3"
            label = ("compensated (lead, Mn_rfob = %.3g kg)" if r.lead else
                     "plain (Mn_rfob = %.3g kg)") % float(r.firmware.get("mass_rfob_kg", 0))
            _plot_step_run(ax_f, r, color, label)
            _plot_step_run(ax_x, r, color, label, signal="pos_m", estimate=None,
                           prediction=False)
        head = "Table 2" + ("" if mv is None else f", Mv = {mv:g} kg")
        if len(groups) == 3:
            head += f" (paper Fig. {13 + n})"
        ax_f.set(title=head, ylabel="reaction force [N]")
        ax_x.set(xlabel="time [s]", ylabel="position [m]")
        for ax in (ax_f, ax_x):
            ax.grid(alpha=0.3)
        ax_f.legend(loc="lower right", fontsize=8)
        name = "table2" if mv is None else f"table2-mv{mv:g}"
        figs.append(_save(fig, out_dir, name, head, STYLE_NOTE))
    return figs


def chirp_window(r: RunData) -> tuple[float, float]:
    scn = r.scenario
    if scn is not None:
        for e in scn.events:
            if e.kind == "force_chirp" and e.at_s is not None:
                return e.at_s, min(scn.duration_s, e.at_s + e.extra.get("duration_s", 0.0))
        return 0.0, scn.duration_s
    sig = r.signals
    s = None if sig is None else sig.get("force_true_n")
    return 0.0, 0.0 if s is None or not len(s.t_s) else float(s.t_s[-1])


def measured_response(r: RunData) -> tuple[np.ndarray, np.ndarray] | None:
    """|F_res / F_cmd| of a chirp run, by the FFT ratio the resonance specs use."""
    from hil.specs import _UnsetError as NotMeasurable  # its documented failure
    from hil.specs import frequency_response

    if r.signals is None:
        return None
    a, b = chirp_window(r)
    try:
        return frequency_response(r.signals, "force_true_n", "force_cmd_n", a, b)
    except NotMeasurable as e:
        r.notes.append(f"no frequency response: {e}")
        return None


def predicted_response(r: RunData, f_hz: np.ndarray) -> np.ndarray | None:
    if r.scenario is None:
        return None
    from hil.analysis import freq_response

    mag, _ = freq_response(r.scenario, 2 * math.pi * f_hz)
    return mag


def chirp_figures(runs: list[RunData], out_dir: Path) -> list[Figure]:
    chirps = [r for r in runs if r.kind == CHIRP and r.signals is not None]
    curves = [(r, m) for r in chirps if (m := measured_response(r)) is not None]
    if not curves:
        return []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    masses = {r.plant.get("mass_kg") for r, _ in curves}
    for i, (r, (f, mag)) in enumerate(sorted(curves, key=lambda c: _sort_key(c[0].mn_ratio))):
        label = _ratio_label(r)
        if len(masses) > 1:
            label += f", M = {float(r.plant.get('mass_kg', 0)):g} kg"
        pos = f > 0  # a log axis has no room for the DC bin
        f, mag = f[pos], mag[pos]
        if not len(f):
            continue
        ax.loglog(f, mag, color=f"C{i}", lw=1.2, label=label)
        fg = np.geomspace(f.min(), f.max(), 400)
        pm = predicted_response(r, fg)
        if pm is not None:
            ax.loglog(fg, pm, color=f"C{i}", lw=1.0, ls="--")
    ax.set(title="|F_res / F_cmd| (paper Fig. 8)", xlabel="frequency [Hz]",
           ylabel="magnitude [-]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return [_save(fig, out_dir, "chirp", "|F_res / F_cmd| (paper Fig. 8)",
                  "solid: measured (FFT ratio over the chirp); dashed: sampled-data model")]


def _first(d: dict[str, Any], *keys: str) -> Any:
    return next((d[k] for k in keys if d.get(k) is not None), None)


def search_probes(search: dict[str, Any]) -> list[tuple[float, float]]:
    out = []
    for p in search.get("probes") or []:
        v, g = ((p.get("value"), _first(p, "growth_per_s", "growth_rate"))
                if isinstance(p, dict) else p[:2])
        if v is not None and g is not None:
            out.append((float(v), float(g)))
    return sorted(out)


def search_figures(search: dict[str, Any] | list[dict[str, Any]] | None,
                   out_dir: Path) -> list[Figure]:
    if isinstance(search, list):  # several searches: one figure each
        return [f for i, s in enumerate(search)
                for f in search_figures({**s, "_index": i}, out_dir)]
    if not search:
        return []
    probes = search_probes(search)
    if not probes:
        return []
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    v, g = zip(*probes, strict=True)
    ax.plot(v, g, "o-", color="C0", label="HIL probes")
    ax.axhline(0.0, color="k", lw=0.8)
    marks = (("eq. (13) limit", ("eq13_limit", "eq13"), "C3", "--"),
             ("exact boundary (sampled model)", ("exact_sampled", "exact_boundary", "exact"),
              "C2", "-."),
             ("estimate from probes", ("estimate",), "C1", ":"))
    known = {**(search.get("predicted") or {}), **search}  # hil.search keeps the model's apart
    for label, keys, color, ls in marks:
        x = _first(known, *keys)
        if isinstance(x, (int, float)):
            ax.axvline(float(x), color=color, ls=ls, label=f"{label}: {float(x):.4g}")
    param = search.get("parameter", "Mn_rfob [kg]")
    ax.set(title="stability boundary search", xlabel=str(param),
           ylabel="growth rate [1/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    name = "search" if "_index" not in search else f"search-{search['_index']}"
    return [_save(fig, out_dir, name, f"eq. (13) boundary search {search.get('name', '')}",
                  "growth rate of the oscillation per probe; > 0 grows (unstable)")]


def all_figures(suite: SuiteData, out_dir: Path) -> list[Figure]:
    return (step_figures(suite.runs, out_dir) + chirp_figures(suite.runs, out_dir)
            + search_figures(suite.search, out_dir))
