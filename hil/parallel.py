"""A suite's scenarios run side by side, one worker process per bus, each taking the next
scenario as it frees up (the longest runs do not wait behind each other in a fixed split).

Lockstep runs keep virtual time whatever the load, so their results do not depend on how
many run at once; what parallel runs change is only the wall time.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from hil.errors import RunError
from hil.modes import RunTarget, run
from hil.outcome import RunOutcome
from hil.scenario import Scenario

TICK_REPORT_S = 1.0  # how often a worker passes its run's tick count on


def _worker(target: RunTarget, jobs: Any, results: Any, index: int) -> None:
    from plant_emulator.lockstep import LOOP_CPU_ENV

    os.environ[LOOP_CPU_ENV] = str(index)  # each worker's tick loop on a CPU of its own
    while (job := jobs.get()) is not None:
        i, scn, out_dir = job
        last = [0.0]

        def tick(k: int, n: int, name: str = scn.name, last: list[float] = last) -> None:
            now = time.monotonic()
            if now - last[0] >= TICK_REPORT_S:
                last[0] = now
                results.put(("tick", name, (k, n)))

        o = run(scn, Path(out_dir), replace(target, progress=tick))
        results.put(("done", i, o))


def run_parallel(scenarios: list[Scenario], out: Path, targets: list[RunTarget],
                 done: Callable[[str, str, RunOutcome], None],
                 ticks: Callable[[str, int, int], None] | None = None,
                 ) -> dict[str, RunOutcome]:
    """Every scenario once, on whichever target (a bus) is free next, into ``out`` / its
    name; ``done(name, channel, outcome)`` as each ends, ``ticks(name, k, n)`` now and
    then while they run. The outcomes come back in the scenarios' order."""
    got = run_each([(s, out / s.name) for s in scenarios], targets, done, ticks)
    return {s.name: o for s, o in zip(scenarios, got, strict=True)}


def run_each(jobs: list[tuple[Scenario, Path]], targets: list[RunTarget],
             done: Callable[[str, str, RunOutcome], None] | None = None,
             ticks: Callable[[str, int, int], None] | None = None) -> list[RunOutcome]:
    """run_parallel's runs, each scenario into its own folder (names may repeat: a
    search's probes); the outcomes in the jobs' order."""
    ctx = mp.get_context("fork")
    todo, results = ctx.Queue(), ctx.Queue()
    for i, (scn, d) in enumerate(jobs):
        todo.put((i, scn, str(d)))
    for _ in targets:
        todo.put(None)
    procs = [ctx.Process(target=_worker, args=(t, todo, results, i),
                         name=f"run-{t.channel}") for i, t in enumerate(targets)]
    for p in procs:
        p.start()
    got: dict[int, RunOutcome] = {}
    try:
        while len(got) < len(jobs):
            try:
                kind, key, payload = results.get(timeout=1.0)
            except queue.Empty:
                if not any(p.is_alive() for p in procs):
                    dead = ", ".join(f"{p.name} (exit {p.exitcode})" for p in procs)
                    raise RunError("hil", f"the run workers ended with "
                                   f"{len(jobs) - len(got)} scenarios left: {dead}"
                                   ) from None
                continue
            if kind == "tick":
                if ticks is not None:
                    ticks(key, *payload)
                continue
            got[key] = payload
            if done is not None:
                done(jobs[key][0].name, payload.summary.get("metadata", {}).get("channel", "?"),
                     payload)
    finally:
        for p in procs:
            if p.is_alive() and len(got) < len(jobs):
                p.terminate()  # SIGTERM: a run stops between two ticks, its trace finished
            p.join()
    return [got[i] for i in range(len(jobs))]
