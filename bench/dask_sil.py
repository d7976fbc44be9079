"""`python -m bench.dask_sil [--cases N] [--workers W]`: the SIL sweep on Dask against the
local pool, on this machine. Prints its figures (and writes bench/dask_results.json).

- local pool: hil.sil_sweep's own process pool, W workers: cases/s.
- Dask: a LocalCluster of W single-threaded workers, started and warmed up first (its
  start is given apart), the same cases with the default batch and with one case a
  task: cases/s, and the scheduling overhead per case = (wall x threads - the workers'
  time inside the batches) / cases, i.e. what Dask adds around the cases (scheduler,
  pickling, comms, the client writing rows, the idle tail of the last batches).
- no-op tasks: Dask's own cost per task and the rate one scheduler hands tasks out at.
- the extrapolation to N workers, with its assumptions printed beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
TABLE2_MC = ROOT / "scenarios" / "sweeps" / "table2_mass_mc.toml"


def _sweep(cases: int) -> Any:
    from hil.sweep import load_sweep

    sd = load_sweep(TABLE2_MC)
    sd.cases = sd.cases[:cases]
    return sd


def _dask_run(address: str, cases: int, batch: int | None) -> dict[str, Any]:
    from hil.scale.dask_sweep import make_executor
    from hil.sil_sweep import run_sweep_sil

    stats: dict[str, Any] = {}
    t = time.perf_counter()
    s = run_sweep_sil(_sweep(cases), Path(tempfile.mkdtemp(prefix="forcehil-bench-dask-")),
                      executor=make_executor(address, batch=batch, stats=stats))
    wall = time.perf_counter() - t
    busy = sum(stats["batch_busy_s"])
    return {"cases": cases, "batch_cases": s["batch_cases"], "batches": s["batches"],
            "wall_s": wall, "cases_per_s": cases / wall, "worker_busy_s": busy,
            "worker_cpu_s": s["worker_cpu_s"],
            "worker_runqueue_wait_s": s["worker_runqueue_wait_s"],
            "overhead_per_case_ms": (wall * s["worker_threads"] - busy) / cases * 1e3,
            "passed": s["passed"]}


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.dask_sil")
    ap.add_argument("--cases", type=int, default=400)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    from distributed import Client, LocalCluster

    from hil.sil_sweep import run_sweep_sil

    res: dict[str, Any] = {"scenario": str(TABLE2_MC.relative_to(ROOT)), "cases": a.cases,
                           "workers": a.workers, "cpus": os.cpu_count(),
                           "loadavg_before": os.getloadavg()}
    t = time.perf_counter()
    s = run_sweep_sil(_sweep(a.cases), Path(tempfile.mkdtemp(prefix="forcehil-bench-pool-")),
                      a.workers)
    wall = time.perf_counter() - t
    res["local_pool"] = {"wall_s": wall, "cases_per_s": a.cases / wall,
                         "worker_cpu_s": s["worker_cpu_s"],
                         "worker_runqueue_wait_s": s["worker_runqueue_wait_s"]}
    t = time.perf_counter()
    with LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        res["cluster_start_s"] = time.perf_counter() - t
        _dask_run(cluster.scheduler_address, 4 * a.workers, 1)  # imports, the C library
        res["dask_default_batch"] = _dask_run(cluster.scheduler_address, a.cases, None)
        res["dask_batch_1"] = _dask_run(cluster.scheduler_address, a.cases, 1)
        n = 2000
        t = time.perf_counter()
        futs = client.map(lambda i: i, range(n), pure=False)
        client.gather(futs)
        noop = time.perf_counter() - t
        del futs
        res["noop_tasks"] = {"tasks": n, "wall_s": noop, "tasks_per_s": n / noop,
                             "ms_per_task": noop / n * 1e3}
    res["loadavg_after"] = os.getloadavg()

    d, one = res["dask_default_batch"], res["dask_batch_1"]
    # one worker's rate: the cases it ran over the time it spent in them (no queueing
    # for the CPU counted: the machine is shared, a cluster node is not)
    per_case_s = d["worker_cpu_s"] / a.cases
    sched_cases_per_s = res["noop_tasks"]["tasks_per_s"] * d["batch_cases"]
    res["extrapolation"] = {
        "case_cpu_s": per_case_s,
        "cases_per_s_per_worker": 1 / per_case_s,
        "scheduler_bound_cases_per_s": sched_cases_per_s,
        "n_workers": {str(n): min(n / per_case_s, sched_cases_per_s) for n in
                      (2, 16, 64, 256, 1024)},
        "assumptions": [
            "each worker is one core as fast as this one's, not shared with other work",
            "cases are independent and cost alike (Table 2: 36,000 ticks each)",
            "a batch of ~1 s keeps Dask's per-task cost (no-op figure) below 1 % per case",
            "the scheduler hands out at most its no-op task rate, times the batch size",
            "the client writes each row (summary.json per case with --out) as it arrives: "
            "at millions of cases per hour, the client's disk and the scheduler bound it",
        ]}
    Path(ROOT / "bench" / "dask_results.json").write_text(json.dumps(res, indent=1) + "\n")

    lp = res["local_pool"]
    print(f"SIL Table 2 Monte Carlo, {a.cases} cases, {a.workers} workers, "
          f"{res['cpus']} CPUs, load {res['loadavg_before'][0]:.1f} -> "
          f"{res['loadavg_after'][0]:.1f}")
    print(f"  local pool:          {lp['cases_per_s']:7.1f} cases/s  ({lp['wall_s']:.1f} s; "
          f"worker CPU {lp['worker_cpu_s']:.1f} s, run-queue wait "
          f"{lp['worker_runqueue_wait_s']:.1f} s)")
    print(f"  LocalCluster start:  {res['cluster_start_s']:7.1f} s (not in the figures below)")
    for name, r in (("dask, default batch", d), ("dask, 1 case a task", one)):
        print(f"  {name + ':':21s}{r['cases_per_s']:7.1f} cases/s  ({r['wall_s']:.1f} s, "
              f"{r['batches']} tasks of {r['batch_cases']}; overhead "
              f"{r['overhead_per_case_ms']:.2f} ms/case; worker CPU {r['worker_cpu_s']:.1f} s, "
              f"run-queue wait {r['worker_runqueue_wait_s']:.1f} s)")
    print(f"  dask / local pool:   {d['cases_per_s'] / lp['cases_per_s']:7.2f} (default batch)")
    nt = res["noop_tasks"]
    print(f"  no-op tasks:         {nt['tasks_per_s']:7.0f} tasks/s "
          f"({nt['ms_per_task']:.2f} ms a task, scheduler + client + worker)")
    ex = res["extrapolation"]
    print(f"  extrapolation: one case {ex['case_cpu_s'] * 1e3:.1f} ms CPU -> "
          f"{ex['cases_per_s_per_worker']:.0f} cases/s per worker; scheduler bound "
          f"{ex['scheduler_bound_cases_per_s']:.0f} cases/s at {d['batch_cases']} a task")
    for n, v in ex["n_workers"].items():
        print(f"    {n:>5} workers: {v:9.0f} cases/s  ({v * 3600 / 1e6:.2f} M cases/h)")
    print("  assuming: " + "; ".join(ex["assumptions"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
