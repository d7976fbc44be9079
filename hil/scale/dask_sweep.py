"""SIL sweeps on a Dask cluster: ``hil sweep FILE --mode sil --cluster ADDRESS``.

The executor hands hil.sil_sweep the same rows as the local pool, so sweep.json and the
pass matrix are the local ones. What differs is where the cases run:

- Cases go out in batches (one Dask task each). A Table 2 case is ~30 ms of C loop and
  specs; Dask's own cost is a few ms per task (scheduler, pickling, the comms), so a
  batch is sized for about a second of work, and small enough that every worker thread
  gets several (the last batches balance the load; a lost worker costs one batch).
- A task carries the scenario's source text and each case's values, not file paths: the
  worker rebuilds the case's scenario from them as hil.sweep.case_scenario does, so it
  needs the project installed (and its SIL library built), not the scenario files.
- Batches are submitted as earlier ones finish (a bounded window), so a campaign of
  millions of cases never sits in memory as tasks.
- Dask re-runs the tasks of a worker that dies (its ``allowed-failures``); the
  scheduler's ``remove-worker`` events name the tasks it had, which sweep.json counts as
  ``retried_batches`` / ``retried_cases``. A batch that kills workers past Dask's limit
  comes back as ERROR rows naming it, never as missing cases.
- Case folders (summary.json, trace.mcap of failed cases) either come back to the client
  (the worker writes them to its own temporary folder and sends the bytes) or are
  written by the workers straight into ``traces_to``, a folder they all see.

Same seeds, same cases (hil.sweep parses them on the client); each case is a
deterministic C run in a process with one BLAS thread (Dask's nanny sets
OPENBLAS_NUM_THREADS=1, hil.sil does too), so the rows do not depend on the workers.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import shutil
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hil.errors import HilError
from hil.sweep import Case, SweepDef

# Seconds of work a batch aims at, and the cost per tick used to size it before any case
# has run: ~0.8 us per tick per Table 2 case (C loop, set-up and specs) on the 2-core CI
# machine; 1 us keeps batches a little shorter where the machine is slower.
TARGET_BATCH_S = 1.0
EST_S_PER_TICK = 1.0e-6
BATCHES_PER_THREAD = 4  # at least this many batches per worker thread (balance, retries)
CONNECT_TIMEOUT_S = 10.0


class ClusterError(HilError):
    """The Dask cluster cannot be reached or used: names the address and the cause."""


def batch_size(n_cases: int, threads: int, ticks_per_case: int) -> int:
    """Cases per task: about TARGET_BATCH_S of work, and at least BATCHES_PER_THREAD
    batches per worker thread."""
    by_time = max(1, round(TARGET_BATCH_S / max(ticks_per_case * EST_S_PER_TICK, 1e-9)))
    by_balance = max(1, math.ceil(n_cases / (max(threads, 1) * BATCHES_PER_THREAD)))
    return min(by_time, by_balance)


def parse_address(address: str) -> tuple[str, int | None]:
    """("local", N) for ``local:N``, else (scheduler address, None)."""
    if address.startswith("local:"):
        n = address.removeprefix("local:")
        if not n.isdigit() or not 1 <= int(n) <= 256:
            raise ClusterError(f"--cluster {address}: local:N needs N workers, 1 to 256")
        return "local", int(n)
    if not address or any(c.isspace() for c in address):
        raise ClusterError(f"--cluster {address!r}: not a scheduler address (tcp://HOST:PORT, "
                           "HOST:PORT, or local:N for a cluster on this machine)")
    return address, None


@contextlib.contextmanager
def connect(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> Iterator[Any]:
    """A distributed.Client on ``address`` (a LocalCluster for ``local:N``, closed after)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as e:
        raise ClusterError("--cluster needs Dask's distributed: pip install "
                           "'forcehil[cluster]'") from e
    where, n = parse_address(address)
    cluster = None
    try:
        if n is not None:
            # one thread per worker process: a case holds the GIL outside its C loop
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
            client = Client(cluster, timeout=timeout_s)
        else:
            client = Client(where, timeout=timeout_s)
    except (OSError, TimeoutError, ValueError) as e:
        if cluster is not None:
            cluster.close()
        raise ClusterError(f"--cluster {address}: no Dask scheduler answers there within "
                           f"{timeout_s:g} s ({type(e).__name__}: {e})") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _run_batch(path: str, source: bytes, cases: list[Case], out: str | None,
               ship: bool, traces: str) -> dict[str, Any]:
    """On a worker: the rows of ``cases``; with ``ship``, each case folder's files as bytes
    (written under a temporary folder here, removed once read)."""
    from hil.scenario import apply_overrides, parse_scenario, scenario_table_from_source
    from hil.sil_sweep import run_case

    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="forcehil-dask-")) if ship else None
    base = tmp if tmp is not None else (None if out is None else Path(out))
    rows = []
    try:
        for c in cases:
            raw = scenario_table_from_source(path, source)
            apply_overrides(raw, dict(c.values))
            scn = parse_scenario(Path(path), raw, source)
            scn.name = f"{scn.name}_{c.name}"  # as hil.sweep.case_scenario names it
            row = run_case(scn, c, base, traces)
            files: dict[str, bytes] = {}
            if tmp is not None and (tmp / c.name).is_dir():
                d = tmp / c.name
                files = {str(f.relative_to(d)): f.read_bytes()
                         for f in sorted(d.rglob("*")) if f.is_file()}
                shutil.rmtree(d)
            rows.append((c.index, row, files))
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return {"rows": rows, "pid": os.getpid(), "busy_s": time.perf_counter() - t0}


def make_executor(address: str, *, batch: int | None = None, traces_to: Path | None = None,
                  stats: dict[str, Any] | None = None
                  ) -> Callable[[SweepDef, Path | None, str, Callable[[int, dict[str, Any]],
                                                                    None]], dict[str, Any]]:
    """A hil.sil_sweep executor running the cases on the Dask cluster at ``address``.
    ``batch``: cases per task (default: batch_size). ``traces_to``: a folder every worker
    can write, for the case folders (default: sent back to the client's ``--out``).
    ``stats``, when given, gets the per-batch worker time (for the benchmark)."""
    parse_address(address)  # a malformed address is refused before anything runs
    if batch is not None and batch < 1:
        raise ClusterError(f"--batch {batch}: must be at least 1 case per task")

    def execute(sd: SweepDef, case_out: Path | None, traces: str,
                on_row: Callable[[int, dict[str, Any]], None]) -> dict[str, Any]:
        from distributed import as_completed

        from hil.scenario import load_scenario

        base = load_scenario(sd.path)
        source = base.source
        t0 = time.monotonic()
        with connect(address) as client:
            try:
                client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
            except TimeoutError:
                raise ClusterError(f"--cluster {address}: the scheduler has no worker "
                                   f"(none joined within {CONNECT_TIMEOUT_S:g} s)") from None
            started_s = time.monotonic() - t0  # a LocalCluster's start is most of it
            nthreads = client.nthreads()
            threads = sum(nthreads.values())
            bs = batch or batch_size(len(sd.cases), threads, base.n_ticks)
            groups = [sd.cases[i:i + bs] for i in range(0, len(sd.cases), bs)]
            if traces_to is not None and case_out is not None:
                traces_to.mkdir(parents=True, exist_ok=True)
                dest, ship = str(traces_to.resolve()), False
            else:
                dest, ship = None, case_out is not None
            token = uuid.uuid4().hex[:12]
            keys = {f"forcehil-sil-{token}-{g}": g for g in range(len(groups))}
            by_key = {v: k for k, v in keys.items()}
            t_start = time.time()
            window = max(2, BATCHES_PER_THREAD * threads)
            pending = iter(range(len(groups)))
            ac = as_completed()

            def submit_next() -> None:
                g = next(pending, None)
                if g is not None:
                    ac.add(client.submit(_run_batch, str(sd.path), source, groups[g], dest,
                                         ship, traces, key=by_key[g], pure=False, retries=0))

            for _ in range(window):
                submit_next()
            busy: list[float] = []
            pids: set[int] = set()
            gave_up: list[str] = []
            for fut in ac:
                g = keys[fut.key]
                try:
                    res = fut.result()
                except Exception as e:  # KilledWorker past allowed-failures, or a bug
                    gave_up.append(f"{fut.key} ({type(e).__name__})")
                    for c in groups[g]:
                        on_row(c.index, {"verdict": "ERROR", "measurements": [],
                                         "ticks_per_s": None,
                                         "error": f"its batch failed on the cluster: "
                                                  f"{type(e).__name__}: {e}"})
                else:
                    busy.append(res["busy_s"])
                    pids.add(res["pid"])
                    for i, row, files in res["rows"]:
                        if files and case_out is not None:
                            d = case_out / sd.cases[i].name
                            for rel, data in files.items():
                                (d / rel).parent.mkdir(parents=True, exist_ok=True)
                                (d / rel).write_bytes(data)
                        on_row(i, row)
                fut.release()
                submit_next()
            retried: set[int] = set()
            lost = 0
            for t, ev in client.get_events("all"):
                if not isinstance(ev, dict) or ev.get("action") != "remove-worker" or (
                        t < t_start or ev.get("expected")):
                    continue
                lost += 1
                for k in (*ev.get("processing-tasks", ()), *ev.get("lost-computed-tasks", ())):
                    if k in keys:
                        retried.add(keys[k])
        if stats is not None:
            stats.update({"batch_busy_s": busy, "worker_pids": sorted(pids)})
        return {"executor": "dask", "cluster": address, "workers": len(nthreads),
                "worker_threads": threads, "cluster_start_s": started_s,
                "batch_cases": bs, "batches": len(groups),
                "workers_lost": lost, "retried_batches": len(retried),
                "retried_cases": sum(len(groups[g]) for g in retried),
                "failed_batches": gave_up,
                "case_dirs": None if case_out is None else str(traces_to or case_out)}

    return execute
