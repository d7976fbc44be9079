"""Sweeps: one scenario run over a grid or a seeded Monte Carlo sample of its parameters.

A scenario declares ``[sweep]``; ``hil sweep`` expands it into cases, runs them in
parallel, each worker on its own bus (vcan0, vcan1, ...) so that their frames never mix,
and collects a pass matrix (case x spec).

    [sweep]
    kind = "monte_carlo"      # or "grid"
    cases = 100               # monte_carlo only
    seed = 1
    [[sweep.params]]
    key = "plant.mass_kg"
    low = 0.8                 # uniform in [low, high]; or mean and sd for a normal
    high = 1.2
    [[sweep.params]]          # grid: a list of values per key, the cases are their product
    key = "firmware.mass_rfob_kg"
    values = [0.8, 1.0, 1.2]
    [[sweep.params]]          # either kind: a fixed multiple of another key's value per case
    key = "firmware.mass_rfob_kg"
    follows = "firmware.mass_dob_kg"
    ratio = 0.85
"""

from __future__ import annotations

import itertools
import json
import multiprocessing as mp
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.errors import ScenarioError
from hil.scenario import Scenario, load_scenario

SWEEP_KEYS = {"kind", "cases", "seed", "params", "parallel"}
PARAM_KEYS = {"key", "low", "high", "mean", "sd", "values", "follows", "ratio"}


@dataclass
class Case:
    index: int
    values: dict[str, float]

    @property
    def name(self) -> str:
        return f"case_{self.index:04d}"


@dataclass
class SweepDef:
    path: Path
    kind: str
    cases: list[Case]
    seed: int
    parallel: int


def parse_sweep(path: Path, raw: Any) -> SweepDef:
    if not isinstance(raw, dict):
        raise ScenarioError(path, "sweep", "must be a table [sweep]")
    for k in raw:
        if k not in SWEEP_KEYS:
            raise ScenarioError(path, f"sweep.{k}", f"unknown key (known: "
                                f"{', '.join(sorted(SWEEP_KEYS))})")
    kind = raw.get("kind")
    if kind not in ("grid", "monte_carlo"):
        raise ScenarioError(path, "sweep.kind", f"must be 'grid' or 'monte_carlo', got {kind!r}")
    params = raw.get("params")
    if not isinstance(params, list) or not params:
        raise ScenarioError(path, "sweep.params", "missing array of tables [[sweep.params]]")
    seed = raw.get("seed", 0)
    parallel = raw.get("parallel", 2)
    if not isinstance(parallel, int) or not 1 <= parallel <= 4:
        raise ScenarioError(path, "sweep.parallel", f"must be 1 to 4 buses, got {parallel!r}")
    rng = random.Random(seed)
    axes: list[tuple[str, list[float]]] = []
    draws: list[tuple[str, Callable[[], float]]] = []
    follows: list[tuple[str, str, float]] = []
    for i, p in enumerate(params):
        key = f"sweep.params[{i}]"
        if not isinstance(p, dict) or "key" not in p:
            raise ScenarioError(path, f"{key}.key", "missing value")
        for k in p:
            if k not in PARAM_KEYS:
                raise ScenarioError(path, f"{key}.{k}", "unknown key")
        name = str(p["key"])
        if "." not in name:
            raise ScenarioError(path, f"{key}.key", f"must be a dotted key like "
                                f"plant.mass_kg, got {name!r}")
        if "follows" in p:
            if "ratio" not in p:
                raise ScenarioError(path, f"{key}.ratio", "missing value (follows needs it)")
            ratio = p["ratio"]
            if isinstance(ratio, bool) or not isinstance(ratio, (int, float)):
                raise ScenarioError(path, f"{key}.ratio", f"must be a number, got {ratio!r}")
            follows.append((name, str(p["follows"]), float(ratio)))
            continue
        if kind == "grid":
            vals = p.get("values")
            if not isinstance(vals, list) or not vals:
                raise ScenarioError(path, f"{key}.values", "a grid needs a list of values")
            axes.append((name, [float(v) for v in vals]))
        elif "low" in p and "high" in p:
            lo, hi = float(p["low"]), float(p["high"])
            if not lo < hi:
                raise ScenarioError(path, f"{key}.high", "must be greater than low")
            draws.append((name, lambda lo=lo, hi=hi: rng.uniform(lo, hi)))
        elif "mean" in p and "sd" in p:
            mu, sd = float(p["mean"]), float(p["sd"])
            draws.append((name, lambda mu=mu, sd=sd: rng.gauss(mu, sd)))
        else:
            raise ScenarioError(path, f"{key}.low", "give low and high, or mean and sd")
    if kind == "grid":
        combos = list(itertools.product(*[v for _, v in axes]))
        cases = [Case(i, dict(zip([k for k, _ in axes], c, strict=True)))
                 for i, c in enumerate(combos)]
    else:
        n = raw.get("cases")
        if not isinstance(n, int) or n < 1:
            raise ScenarioError(path, "sweep.cases", f"must be a whole number >= 1, got {n!r}")
        cases = [Case(i, {k: d() for k, d in draws}) for i in range(n)]
    for name, leader, ratio in follows:
        i = [k for k, _ in axes] + [k for k, _ in draws]
        if leader not in i:
            raise ScenarioError(path, "sweep.params", f"{name} follows {leader!r}, which no "
                                f"other [[sweep.params]] key sets (known: {', '.join(i)})")
        for c in cases:
            c.values[name] = ratio * c.values[leader]
    sd_ = SweepDef(path, kind, cases, int(seed), parallel)
    for c in cases:  # every case must be a valid scenario before anything starts
        case_scenario(sd_, c)
    return sd_


def case_scenario(sd: SweepDef, case: Case) -> Scenario:
    scn = load_scenario(sd.path, dict(case.values))
    scn.name = f"{scn.name}_{case.name}"
    return scn


def _worker(args: tuple[Path, int, list[Case], str, Path, Any]) -> None:
    path, _, cases, channel, out, queue = args
    from hil.modes import RunTarget, run

    sd = load_sweep(path)
    for c in cases:
        o = run(case_scenario(sd, c), out / c.name, RunTarget("lockstep", channel))
        queue.put((c.index, o.verdict, [m.to_dict() for m in o.measurements], o.error,
                   o.summary["metrics"].get("ticks_per_s")))


def load_sweep(path: Path) -> SweepDef:
    import tomllib

    raw = tomllib.loads(path.read_text())
    if "sweep" not in raw:
        raise ScenarioError(path, "sweep", "this scenario declares no [sweep]")
    return parse_sweep(path, raw["sweep"])


def run_sweep(sd: SweepDef, out: Path, parallel: int,
              progress: Callable[[int, str], None] | None = None) -> dict[str, Any]:
    """Cases split over ``parallel`` workers, worker i on vcan<i>."""
    out.mkdir(parents=True, exist_ok=True)
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    shares = [sd.cases[i::parallel] for i in range(parallel)]
    procs = [ctx.Process(target=_worker, args=((sd.path, i, shares[i], f"vcan{i}", out,
                                                queue),)) for i in range(parallel)]
    t0 = time.monotonic()
    for p in procs:
        p.start()
    results: dict[int, dict[str, Any]] = {}
    while len(results) < len(sd.cases):
        try:
            idx, verdict, meas, error, rate = queue.get(timeout=1.0)
        except Exception:
            if not any(p.is_alive() for p in procs):
                break
            continue
        results[idx] = {"verdict": verdict, "measurements": meas, "error": error,
                        "ticks_per_s": rate}
        if progress:
            progress(len(results), f"{sd.cases[idx].name}: {verdict}")
    for p in procs:
        p.join()
    summary = sweep_summary(sd, results, time.monotonic() - t0, parallel)
    (out / "sweep.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def sweep_summary(sd: SweepDef, results: dict[int, dict[str, Any]], wall_s: float,
                  parallel: int, **extra: Any) -> dict[str, Any]:
    """sweep.json: the pass matrix (case x spec) from each case's result row, whatever
    executed the cases (buses in the VM, SIL workers)."""
    specs = sorted({m["name"] for r in results.values() for m in r["measurements"]})
    matrix = []
    for c in sd.cases:
        r = results.get(c.index)
        row: dict[str, Any] = {"case": c.name, "values": c.values,
                               "verdict": "MISSING" if r is None else r["verdict"]}
        if r is not None:
            row.update({m["name"]: m["outcome"] for m in r["measurements"]})
            row["error"] = r["error"]
        matrix.append(row)
    return {
        "scenario": str(sd.path), "kind": sd.kind, "seed": sd.seed, "cases": len(sd.cases),
        **({"mode": extra.pop("mode")} if "mode" in extra else {}),
        "parallel_buses": parallel, **extra, "wall_s": wall_s,
        "passed": sum(1 for r in matrix if r["verdict"] == "PASS"),
        "failed": sum(1 for r in matrix if r["verdict"] == "FAIL"),
        "errors": sum(1 for r in matrix if r["verdict"] not in ("PASS", "FAIL")),
        "specs": specs, "matrix": matrix,
    }


def exit_code(summary: dict[str, Any]) -> int:
    """0 all passed, 1 a case failed, 2 a case could not run."""
    return 2 if summary["errors"] else (1 if summary["failed"] else 0)


def matrix_table(summary: dict[str, Any], max_rows: int = 200) -> str:
    specs = summary["specs"]
    keys = sorted({k for r in summary["matrix"] for k in r["values"]})
    head = ["case", *keys, *specs, "verdict"]
    rows = [head]
    mark = {"PASS": ".", "FAIL": "F", "UNSET": "U", "MEASURED": "m"}
    for r in summary["matrix"][:max_rows]:
        rows.append([r["case"], *[f"{r['values'][k]:.4g}" for k in keys],
                     *[mark.get(r.get(s, "-"), "-") for s in specs], r["verdict"]])
    widths = [max(len(x[i]) for x in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(x, widths, strict=True)) for x in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(f"\n{summary['passed']} passed, {summary['failed']} failed, "
                 f"{summary['errors']} errors of {summary['cases']} cases "
                 f"on {summary['parallel_buses']} buses in {summary['wall_s']:.0f} s "
                 "(. PASS, F FAIL, U UNSET, m measured: no limit)")
    return "\n".join(lines)
