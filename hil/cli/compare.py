"""`hil compare SCENARIO --out DIR`: model, SIL and HIL side by side.

The model is the sampled-data prediction (hil.predictions); SIL runs the C core in
process (hil.sil); HIL is `hil run` in a process of its own (into the VM where the
kernel has no vcan). Settling and overshoot must agree within 3 %, the steady state
within 0.5 % (the paper suite's tolerances); the force traces' largest difference is
reported. Exit 0 when all three agree, 1 when they do not, 2 when a run broke.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

TOL_PCT = {"settling_time_s": 3.0, "overshoot_pct": 3.0, "steady_state_n": 0.5}


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("compare", help="model vs SIL vs HIL for one scenario")
    p.add_argument("scenario", type=Path, help="scenario file (TOML)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--no-hil", action="store_true", help="model and SIL only")
    from hil.cli.common import add_bus_args
    add_bus_args(p)  # the HIL run's rig, passed on to its `hil run`
    p.set_defaults(func=run)


def _metrics(t: Any, y: Any, ref: float, t0: float, band_pct: float = 2.0) -> dict[str, float]:
    import numpy as np

    from hil.specs import step_time

    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    m = t >= t0 - 1e-12
    try:
        settle = step_time("settling_time", t[m], y[m], ref, t0, band_pct)
    except Exception:
        settle = float("nan")
    tail = y[t >= t[-1] - 0.1 * (t[-1] - t0)]
    return {"settling_time_s": settle,
            "overshoot_pct": max(0.0, (float(np.max(y[m])) - ref) / ref * 100),
            "steady_state_n": float(np.mean(tail))}


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from hil import predictions, sil
    from hil.cli.common import parse_sets, rig_argv, run_target
    from hil.scenario import load_scenario

    sets = parse_sets(args.set)
    scn = load_scenario(args.scenario, sets)
    if not args.no_hil:
        run_target(args, scn)  # a rig the HIL run would refuse: refused before the model
        rig = rig_argv(args)
    args.out.mkdir(parents=True, exist_ok=True)
    pred = predictions.prepare(scn, args.out / "model", force=True)
    assert pred is not None
    ref = scn.ideal_force_n()
    t0 = max([e.at_s for e in scn.events if e.kind == "force" and e.at_s is not None],
             default=0.0)
    rows: dict[str, dict[str, float]] = {}
    traces: dict[str, tuple[Any, Any]] = {}
    mt, my = pred["step"]["t_s"], pred["step"]["force_n"]
    rows["model"] = _metrics(mt, my, ref, t0)
    traces["model"] = (np.asarray(mt), np.asarray(my))

    so = sil.run_sil(scn, args.out / "sil", prediction=pred)
    if so.result is None:
        print(f"hil compare: SIL failed: {so.outcome.error}", file=sys.stderr)
        return 2
    st = np.arange(so.result.n_ticks) * scn.period_s
    traces["sil"] = (st, so.result.cols[sil.FTRUE])
    rows["sil"] = _metrics(*traces["sil"], ref, t0)

    if not args.no_hil:
        hdir = args.out / "hil"
        cmd = [sys.executable, "-m", "hil.cli", "run", str(args.scenario), "--out", str(hdir),
               *rig]
        for s in args.set:
            cmd += ["--set", s]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode not in (0, 1):
            print(r.stdout[-2000:], r.stderr[-2000:], file=sys.stderr)
            print("hil compare: the HIL run broke", file=sys.stderr)
            return 2
        from hil.trace.format import TRUTH_TOPIC
        from hil.trace.model import open_trace

        tr = open_trace(hdir / "trace.mcap")
        recs = tr.records(TRUTH_TOPIC)
        ht = np.array([x.data["t_s"] for x in recs])
        hy = np.array([x.data["force_true_n"] for x in recs])
        traces["hil"] = (ht, hy)
        rows["hil"] = _metrics(ht, hy, ref, t0)

    ok = True
    lines = [f"compare {scn.name}: reference {ref:.6g} N", "",
             f"{'':18}" + "".join(f"{k:>14}" for k in rows) + "   agree (tolerance)"]
    for key, tol in TOL_PCT.items():
        vals = [rows[k][key] for k in rows]
        m0 = rows["model"][key]
        # overshoot and settling within tol % of the model's value; steady state of ref
        scale = abs(ref) if key == "steady_state_n" else abs(m0)
        agree = all(abs(v - m0) <= tol / 100 * scale for v in vals)
        ok &= agree
        lines.append(f"{key:18}" + "".join(f"{v:14.6g}" for v in vals)
                     + f"   {'yes' if agree else 'NO'} ({tol:g} %)")
    diffs: dict[str, float] = {}
    names = list(traces)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            ta, ya = traces[a]
            tb, yb = traces[b]
            lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
            tt = ta[(ta >= lo) & (ta <= hi)]
            diffs[f"{a}-{b}"] = float(np.max(np.abs(np.interp(tt, ta, ya)
                                                    - np.interp(tt, tb, yb))))
    lines.append("")
    lines += [f"max |force_true_n difference| {k}: {v:.3g} N ({v / abs(ref) * 100:.3g} % of "
              f"F_res)" for k, v in diffs.items()]
    lines.append(f"\ncompare: {'AGREE' if ok else 'DISAGREE'}")
    print("\n".join(lines))
    (args.out / "compare.json").write_text(json.dumps(
        {"scenario": scn.name, "reference_n": ref, "rows": rows, "max_abs_diff_n": diffs,
         "tolerance_pct": TOL_PCT, "agree": ok}, indent=2) + "\n")
    return 0 if ok else 1
