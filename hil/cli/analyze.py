"""`hil analyze SCENARIO [--out DIR]`: control-model predictions, plots and a JSON file."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from hil.cli.common import parse_sets


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("analyze", help="predict a scenario's response from the control model")
    p.add_argument("scenario", type=Path, help="scenario file (TOML)")
    p.add_argument("--out", type=Path, help="folder for prediction.json and the PNG plots")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value, e.g. --set firmware.mass_rfob_kg=0.8")
    p.add_argument("--no-boundary", action="store_true",
                   help="skip the Mn_rfob stability-boundary search")
    p.set_defaults(func=run)


def _f(x: float | None, fmt: str = ".4g", unit: str = "") -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:{fmt}}{unit}"


def format_prediction(pr: Any) -> str:
    """A readable table: one column per model."""
    models = [("sampled", pr.sampled), ("continuous", pr.continuous),
              ("cont.+amp", pr.continuous_amp)]
    rows: list[tuple[str, list[str]]] = [
        ("steady state [N]", [_f(m.steady_state_n, ".6g") for _, m in models]),
        ("rise time 10-90 % [s]", [_f(m.rise_time_s) for _, m in models]),
        ("settling 2 % [s]", [_f(m.settling_time_s) for _, m in models]),
        ("overshoot [%]", [_f(m.overshoot_pct, ".4g") for _, m in models]),
        ("peak time [s]", [_f(m.peak_time_s) for _, m in models]),
        ("stable", ["yes" if m.stable else "NO" for _, m in models]),
        ("max growth rate [1/s]", [_f(m.max_growth_rate_per_s) for _, m in models]),
        ("resonance [rad/s]", [_f(m.resonance_rad_s) for _, m in models]),
        ("resonance peak [dB]", [_f(m.resonance_peak_db) for _, m in models]),
    ]
    for loop in ("L1", "L2", "L3"):
        rows.append((f"{loop} phase margin [deg]",
                     [f"{_f(m.margins[loop].phase_margin_deg, '.3g')} @ "
                      f"{_f(m.margins[loop].gain_crossover_rad_s, '.4g')}" for _, m in models]))
        rows.append((f"{loop} gain margin [dB]",
                     [f"{_f(m.margins[loop].gain_margin_db, '.3g')} @ "
                      f"{_f(m.margins[loop].phase_crossover_rad_s, '.4g')}" for _, m in models]))
        rows.append((f"{loop} open-loop unstable poles",
                     [str(m.margins[loop].open_loop_unstable_poles) for _, m in models]))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(16, *(len(c) for _, cs in rows for c in cs))
    head = f"{'':{w0}}  " + "  ".join(f"{n:>{w1}}" for n, _ in models)
    lines = [f"prediction for {pr.name}", head, "-" * len(head)]
    lines += [f"{n:{w0}}  " + "  ".join(f"{c:>{w1}}" for c in cs) for n, cs in rows]
    mb = pr.mass_boundary
    lines.append("")
    lines.append(f"Mn_rfob = {pr.params.mass_rfob:g} kg; eq. (13) limit "
                 f"1/Cf + (Ktn_rfob/Kt) M = {mb['eq13_limit']:.6g} kg")
    for key, label in (("continuous", "continuous (paper)"),
                       ("continuous_amp", "continuous + amplifier"), ("sampled", "sampled-data")):
        if f"upper_{key}" in mb:
            up = mb[f"upper_{key}"]
            gap = mb[f"gap_{key}_pct"]
            lines.append(f"  exact limit, {label:24s} {_f(up, '.6g')} kg"
                         + ("" if gap is None else f"  ({gap:+.2f} % vs eq. 13)"))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from hil.scenario import load_scenario

    scn = load_scenario(args.scenario, parse_sets(args.set))  # bad input: exit 2
    from hil.analysis import predict
    from hil.analysis.plots import plot_bode_closed, plot_loops, plot_step

    pr = predict(scn, boundary=not args.no_boundary)
    print(format_prediction(pr))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "prediction.json").write_text(
            json.dumps(pr.to_dict(), indent=2, default=str, allow_nan=True) + "\n")
        files = [
            plot_step(pr.params, scn.duration_s, args.out / "step.png", scn.name),
            plot_bode_closed(pr.params, args.out / "bode_fres_fcmd.png", scn.name),
            plot_loops(pr.params, args.out / "bode_loops.png", scn.name),
        ]
        print(f"\nwrote {args.out / 'prediction.json'}, " + ", ".join(f.name for f in files))
    return 0
