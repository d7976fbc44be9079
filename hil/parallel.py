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


def _worker(target: RunTarget, out: str, jobs: Any, results: Any, index: int) -> None:
    from plant_emulator.lockstep import LOOP_CPU_ENV

    os.environ[LOOP_CPU_ENV] = str(index)  # each worker's tick loop on a CPU of its own
    while (scn := jobs.get()) is not None:
        last = [0.0]

        def tick(k: int, n: int, name: str = scn.name, last: list[float] = last) -> None:
            now = time.monotonic()
            if now - last[0] >= TICK_REPORT_S:
                last[0] = now
                results.put(("tick", name, (k, n)))

        o = run(scn, Path(out) / scn.name, replace(target, progress=tick))
        results.put(("done", scn.name, o))


def run_parallel(scenarios: list[Scenario], out: Path, targets: list[RunTarget],
                 done: Callable[[str, str, RunOutcome], None],
                 ticks: Callable[[str, int, int], None] | None = None,
                 ) -> dict[str, RunOutcome]:
    """Every scenario once, on whichever target (a bus) is free next; ``done(name,
    channel, outcome)`` as each ends, ``ticks(name, k, n)`` now and then while they run.
    The outcomes come back in the scenarios' order."""
    ctx = mp.get_context("fork")
    jobs, results = ctx.Queue(), ctx.Queue()
    for scn in scenarios:
        jobs.put(scn)
    for _ in targets:
        jobs.put(None)
    procs = [ctx.Process(target=_worker, args=(t, str(out), jobs, results, i),
                         name=f"run-{t.channel}") for i, t in enumerate(targets)]
    for p in procs:
        p.start()
    got: dict[str, RunOutcome] = {}
    try:
        while len(got) < len(scenarios):
            try:
                kind, name, payload = results.get(timeout=1.0)
            except queue.Empty:
                if not any(p.is_alive() for p in procs):
                    dead = ", ".join(f"{p.name} (exit {p.exitcode})" for p in procs)
                    raise RunError("hil", f"the run workers ended with "
                                   f"{len(scenarios) - len(got)} scenarios left: {dead}"
                                   ) from None
                continue
            if kind == "tick":
                if ticks is not None:
                    ticks(name, *payload)
                continue
            got[name] = payload
            done(name, payload.summary.get("metadata", {}).get("channel", "?"), payload)
    finally:
        for p in procs:
            if p.is_alive() and len(got) < len(scenarios):
                p.terminate()  # SIGTERM: a run stops between two ticks, its trace finished
            p.join()
    return {s.name: got[s.name] for s in scenarios}
