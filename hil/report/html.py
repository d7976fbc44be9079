"""report.html: one self-contained page per suite; figures are PNG files beside it.

PNGs rather than Plotly or Vega-Lite: the page opens offline, from a CI artifact or an
e-mail, with no script to load (a trace's 10 kHz signals as JSON would make a page of
megabytes per run), and a figure looks the same everywhere. A reader who wants to zoom
clicks a figure for the full-size PNG, or opens the run's trace.mcap in Foxglove
(foxglove/forcehil-layout.json). tests/hil/test_report_browser.py opens the page in
Chromium.
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

from hil.report.data import STEP, RunData, SuiteData, load_suite_dir
from hil.report.figures import Figure, all_figures
from hil.report.junit import write_junit

# spec kind -> key of prediction.json holding the model's value of the same quantity
PREDICTED_KEYS = {
    "steady_state": "steady_state_n",
    "settling_time": "settling_time_s",
    "rise_time": "rise_time_s",
    "peak_time": "peak_time_s",
    "overshoot": "overshoot_pct",
    "resonance_frequency": "resonance_hz",
    "resonance_peak": "resonance_peak",
}

CSS = """
body { font-family: sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 90%; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; }
th { background: #f0f0f0; }
td.num { text-align: right; font-family: monospace; }
.PASS, .HOLDS { color: #1a7f37; font-weight: bold; }
.FAIL, .UNSET, .ERROR, .DOES-NOT-HOLD { color: #cf222e; font-weight: bold; }
.MEASURED { color: #57606a; }
img { max-width: 100%; }
figure { margin: 1em 0 2em; } figcaption { font-size: 85%; color: #555; }
"""


def _e(x: Any) -> str:
    return html.escape(str(x))


def _num(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    try:
        x = float(v)
    except (TypeError, ValueError):
        return _e(v)
    return _e(f"{x:.4g} {unit}".rstrip()) if math.isfinite(x) else _e(str(x))


def _outcome(o: Any) -> str:
    o = str(o)
    return f'<span class="{_e(o.replace(" ", "-"))}">{_e(o)}</span>'


def _table(head: list[str], rows: list[list[str]], num_cols: set[int] | None = None,
           table_id: str = "") -> str:
    num_cols = num_cols or set()
    out = [f'<table id="{_e(table_id)}">' if table_id else "<table>",
           "<tr>" + "".join(f"<th>{_e(h)}</th>" for h in head) + "</tr>"]
    for r in rows:
        out.append("<tr>" + "".join(
            f'<td class="num">{c}</td>' if i in num_cols else f"<td>{c}</td>"
            for i, c in enumerate(r)) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def predicted_of(run: RunData, m: dict[str, Any]) -> float | None:
    """The model's value for a measurement: the spec's own, else prediction.json's."""
    if m.get("predicted") is not None:
        return float(m["predicted"])
    key = PREDICTED_KEYS.get(str(m.get("kind")))
    return None if key is None else run.prediction_value(key)


def rel_diff_pct(measured: Any, predicted: float | None) -> float | None:
    if measured is None or predicted is None or predicted == 0:
        return None
    return (float(measured) - predicted) / abs(predicted) * 100


def verdict_rows(suite: SuiteData) -> list[list[str]]:
    rows = []
    for r in suite.runs:
        if r.error:
            rows.append([_e(r.name), "(rig)", "-", "-", "-", _outcome("ERROR") + " "
                         + _e(r.error)])
        for m in r.measurements:
            unit = str(m.get("unit", ""))
            rows.append([_e(r.name), _e(m.get("name")), _num(m.get("value"), unit),
                         _num(predicted_of(r, m), unit), _e(m.get("limit") or "-"),
                         _outcome(m.get("outcome")) + (
                             f" {_e(m['detail'])}" if m.get("outcome") == "UNSET"
                             and m.get("detail") else "")])
    return rows


def comparison_rows(suite: SuiteData) -> list[list[str]]:
    rows = []
    for r in suite.runs:
        for m in r.measurements:
            pred = predicted_of(r, m)
            if pred is None:
                continue
            unit = str(m.get("unit", ""))
            d = rel_diff_pct(m.get("value"), pred)
            rows.append([_e(r.name), _e(m.get("name")), _e(m.get("kind")),
                         _num(m.get("value"), unit), _num(pred, unit),
                         "-" if d is None else _e(f"{d:+.2f} %")])
    return rows


def check_rows(suite: SuiteData) -> list[list[str]]:
    rows = []
    for c in suite.checks:
        claim = bool(c.get("informational")) or c.get("outcome") in ("HOLDS", "DOES NOT HOLD")
        rows.append([_e(c.get("name")), "claim" if claim else "check",
                     _e(f"{c.get('kind')} {c.get('spec')}"), _e(c.get("detail", "")),
                     _outcome(c.get("outcome")), _e(c.get("doc", ""))])
    return rows


def _metric(run: RunData, kind: str, **params: Any) -> float | None:
    """A step metric as the run measured it, else measured now on the trace's signals."""
    m = run.measurement(kind)
    if m is not None:
        return None if m.get("value") is None else float(m["value"])
    if run.scenario is None or run.signals is None:
        return None
    from hil.specs import SpecDef, evaluate

    p = {"expected": "ideal", "band_pct": 2.0, **params}
    return evaluate(SpecDef(kind, kind, "force_true_n", p), run.scenario, run.signals).value


def _table2_margin_lookup() -> dict[tuple[float, bool], dict[str, Any]]:
    from hil.analysis.paper import table2_margins

    return {(round(r["mv_kg"], 3), bool(r["compensated"])): r for r in table2_margins()}


def table2_rows(suite: SuiteData) -> list[list[str]]:
    """Oscillation peaks, overshoot, settling and predicted phase margins (Table 2)."""
    steps = [r for r in suite.runs if r.kind == STEP]
    if len({r.lead for r in steps}) < 2:
        return []
    paper: dict[tuple[float, bool], dict[str, Any]] | None = None
    rows = []
    for r in sorted(steps, key=lambda r: (-float(r.firmware.get("mass_dob_kg", 0)), not r.lead)):
        mv = float(r.firmware.get("mass_dob_kg", math.nan))
        pm = r.phase_margins()
        if not pm:  # no prediction.json: the paper's parameters, as hil.analysis has them
            paper = _table2_margin_lookup() if paper is None else paper
            row = paper.get((round(mv, 3), r.lead), {})
            pm = {loop: row.get(f"sampled_{loop}_pm_deg") for loop in ("L1", "L2", "L3")}
        rows.append([_e(r.name), _num(mv, "kg"), "compensated" if r.lead else "plain",
                     _num(_metric(r, "oscillation_peaks")), _num(_metric(r, "overshoot"), "%"),
                     _num(_metric(r, "settling_time"), "s"),
                     _num(r.prediction_value("overshoot_pct"), "%"),
                     _num(r.prediction_value("settling_time_s"), "s"),
                     *(_num(pm.get(loop), "deg") for loop in ("L1", "L2", "L3"))])
    return rows


def _figure_html(fig: Figure, base: Path) -> str:
    rel = fig.path.relative_to(base).as_posix()
    return (f'<figure><a href="{_e(rel)}"><img src="{_e(rel)}" alt="{_e(fig.title)}"></a>'
            f"<figcaption>{_e(fig.title)}. {_e(fig.caption)}</figcaption></figure>")


def render(suite: SuiteData, figures: list[Figure]) -> str:
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'>"
             f"<title>forcehil suite {_e(suite.name)}</title><style>{CSS}</style></head><body>",
             f"<h1>Suite {_e(suite.name)}: {_outcome(suite.verdict)}</h1>"]
    if suite.description:
        parts.append(f"<p>{_e(suite.description)}</p>")
    parts += ["<h2>Verdicts</h2>", _table(
        ["scenario", "spec", "measured", "predicted", "limit", "verdict"],
        verdict_rows(suite), {2, 3}, "verdicts")]
    if suite.checks:
        parts += ["<h2>Suite checks and claims</h2>", _table(
            ["name", "type", "what", "values", "outcome", "why"], check_rows(suite))]
    comp = comparison_rows(suite)
    if comp:
        parts += ["<h2>Measured against predicted</h2>",
                  "<p>Predicted: the sampled-data model of the same parameters "
                  "(prediction.json); difference relative to the prediction.</p>",
                  _table(["scenario", "spec", "kind", "measured", "predicted", "difference"],
                         comp, {3, 4, 5})]
    t2 = table2_rows(suite)
    if t2:
        parts += ["<h2>Table 2: phase-lead compensation</h2>", _table(
            ["scenario", "Mv", "variant", "oscillation peaks", "overshoot", "settling",
             "predicted overshoot", "predicted settling", "PM L1", "PM L2", "PM L3"],
            t2, set(range(3, 11)) | {1})]
    searches = suite.search if isinstance(suite.search, list) else [suite.search] if (
        suite.search) else []
    for s in searches:
        flat = {**s, **{f"predicted {k}": v for k, v in (s.get("predicted") or {}).items()}}
        parts += [f"<h2>Stability boundary search {_e(s.get('name', ''))}</h2>", _table(
            ["quantity", "value"],
            [[_e(k), _num(v) if isinstance(v, (int, float)) else _e(v)]
             for k, v in flat.items() if k not in ("probes", "predicted")], {1})]
    if figures:
        parts.append("<h2>Figures</h2>")
        parts += [_figure_html(f, suite.path) for f in figures]
    notes = [(r.name, n) for r in suite.runs for n in r.notes]
    if notes:
        parts += ["<h2>Notes</h2>", "<ul>"] + [f"<li>{_e(a)}: {_e(b)}</li>"
                                               for a, b in notes] + ["</ul>"]
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_suite_report(suite_dir: Path) -> dict[str, Path]:
    suite = load_suite_dir(suite_dir)
    out: dict[str, Path] = {"junit": write_junit(suite, suite_dir / "junit.xml")}
    figures = all_figures(suite, suite_dir)
    page = suite_dir / "report.html"
    page.write_text(render(suite, figures))
    out["html"] = page
    out.update({f.name: f.path for f in figures})
    return out
