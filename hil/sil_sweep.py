"""Sweeps in software-in-the-loop: the cases of a [sweep] on every core, no CAN, no VM.

Same cases (hil.sweep.parse_sweep), same specs and the same sweep.json and pass matrix as
`hil sweep`; each worker process owns its C core instances. Per case the run is one C
call per block of ticks (hil.sil), so the cost is the plant's set-up (two matrix
exponentials) and the specs, not the tick loop. A case writes no trace unless asked:
``traces="failed"`` writes trace.mcap (hil.sil.run_sil) for the cases that did not pass,
``"all"`` for every case. Each row carries the worker's CPU time and the time it waited
for a CPU (the run queue, /proc/self/schedstat), so that a slow sweep on a shared
machine says whether it computed or queued.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hil.outcome import verdict_of
from hil.scenario import Scenario
from hil.sweep import Case, SweepDef, case_scenario, load_sweep, sweep_summary

TRACES = ("none", "failed", "all")


def _run_delay_ns() -> int:
    """Nanoseconds this process has waited on a run queue (0 where not available)."""
    try:
        return int(Path("/proc/self/schedstat").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return 0


def _run_case(sd: SweepDef, index: int, out: Path | None, traces: str = "none"
              ) -> dict[str, Any]:
    c = sd.cases[index]
    return run_case(case_scenario(sd, c), c, out, traces)


def run_case(scn: Scenario, c: Case, out: Path | None, traces: str = "none"
             ) -> dict[str, Any]:
    """One case's row (what the pool and the cluster executors both return per case)."""
    cpu0, wait0 = time.process_time(), _run_delay_ns()
    row = _case_row(scn, c, out, traces)
    row["cpu_s"] = time.process_time() - cpu0
    row["runqueue_wait_s"] = (_run_delay_ns() - wait0) / 1e9
    return row


def _case_row(scn: Scenario, c: Case, out: Path | None, traces: str) -> dict[str, Any]:
    from hil import predictions, sil

    d = (out or Path("build") / "sil_sweep") / c.name
    try:
        pred = None
        if predictions.needs_prediction(scn):
            pred = predictions.prepare(scn, d)
        res = sil.simulate(scn)
        if res.error:
            ms = []
            verdict, error = "ERROR", res.error
        else:
            ms = sil.measure(scn, res, pred)
            verdict = verdict_of(None, ms)
            error = None
        traced = traces == "all" or (traces == "failed" and verdict != "PASS")
        if traced:  # deterministic: the run again, with its trace and full summary.json
            sil.run_sil(scn, d, trace=True, prediction=pred)
    except Exception as e:  # a case that cannot run is an ERROR row, not a dead sweep
        return {"verdict": "ERROR", "measurements": [], "error": f"{type(e).__name__}: {e}",
                "ticks_per_s": None}
    row = {"verdict": verdict, "measurements": [m.to_dict() for m in ms], "error": error,
           "ticks_per_s": res.n_ticks / res.loop_wall_s if res.loop_wall_s > 0 else None}
    if out is not None and not traced:
        d.mkdir(parents=True, exist_ok=True)
        (d / "summary.json").write_text(json.dumps({"scenario": scn.name, "mode": "sil",
                                                    "values": c.values, **row}, indent=1))
    return row


_SD: SweepDef | None = None


def _work(args: tuple[str, list[int], str | None, str]
          ) -> list[tuple[int, dict[str, Any]]]:
    global _SD
    path, indexes, out, traces = args
    if _SD is None or str(_SD.path) != path:
        _SD = load_sweep(Path(path))
    return [(i, _run_case(_SD, i, None if out is None else Path(out), traces))
            for i in indexes]


# A cluster executor (hil.scale.dask_sweep): runs the cases of ``sd`` and hands each
# (index, row) to ``on_row`` as it arrives, rows as run_case makes them; returns what it
# adds to sweep.json (its workers, batches, retries).
CaseExecutor = Callable[[SweepDef, Path | None, str, Callable[[int, dict[str, Any]], None]],
                        dict[str, Any]]


def run_sweep_sil(sd: SweepDef, out: Path, workers: int | None = None, *,
                  case_dirs: bool = False, traces: str = "none",
                  progress: Callable[[int, str], None] | None = None,
                  executor: CaseExecutor | None = None) -> dict[str, Any]:
    """Cases over ``workers`` processes (default: one per core); sweep.json in ``out``.
    ``case_dirs``: a summary.json per case; ``traces``: none, failed or all (a case
    folder with trace.mcap for those cases, whatever ``case_dirs`` says). ``executor``:
    the cases elsewhere (a Dask cluster) instead of this machine's pool."""
    global _SD
    if traces not in TRACES:
        raise ValueError(f"traces must be one of {', '.join(TRACES)}, got {traces!r}")
    out.mkdir(parents=True, exist_ok=True)
    workers = workers or os.cpu_count() or 1
    _SD = sd  # forked workers inherit the parsed cases
    t0 = time.monotonic()
    case_out = out if case_dirs or traces != "none" else None
    results: dict[int, dict[str, Any]] = {}

    def on_row(i: int, r: dict[str, Any]) -> None:
        results[i] = r
        if progress:
            progress(len(results), f"{sd.cases[i].name}: {r['verdict']}")

    extra: dict[str, Any] = {"executor": "local"}
    if executor is not None:
        extra = executor(sd, case_out, traces, on_row)
        workers = int(extra.get("workers", workers))
    else:
        _local_pool(sd, None if case_out is None else str(case_out), traces, workers, on_row)
    summary = sweep_summary(sd, results, time.monotonic() - t0, workers, **{
        "mode": "sil", "workers": workers, "traces": traces,
        # summed over the workers: computing, and waiting for a CPU held by others
        "worker_cpu_s": sum(r.get("cpu_s", 0.0) for r in results.values()),
        "worker_runqueue_wait_s": sum(r.get("runqueue_wait_s", 0.0)
                                      for r in results.values()),
        "measurements": {c.name: results[c.index]["measurements"] for c in sd.cases
                         if c.index in results}, **extra})
    (out / "sweep.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def _local_pool(sd: SweepDef, case_out: str | None, traces: str, workers: int,
                on_row: Callable[[int, dict[str, Any]], None]) -> None:
    # small chunks keep both cores busy to the end; big enough that the pipe is no cost
    chunk = max(1, min(25, len(sd.cases) // (workers * 8) or 1))
    jobs = [(str(sd.path), list(range(i, min(i + chunk, len(sd.cases)))), case_out, traces)
            for i in range(0, len(sd.cases), chunk)]
    if workers == 1:
        for rows in map(_work, jobs):
            for i, r in rows:
                on_row(i, r)
        return
    with mp.get_context("fork").Pool(workers) as pool:
        for rows in pool.imap_unordered(_work, jobs):
            for i, r in rows:
                on_row(i, r)
