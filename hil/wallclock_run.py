"""`hil run --mode wallclock`: a HIL run whose plant paces ticks by the clock.

The run is hil.run.run_scenario with plant_emulator.wallclock.run_wallclock as its tick
loop; the timing (latency, lateness, misses, overruns, what real-time settings were
granted) is added to summary.json. Latency reaches the specs as the signal latency_us
(spec kinds latency_p99, missed_per_s). Numbers taken inside the test VM (software
emulation) say only that the loop works, not how fast a real rig would be.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from hil.run import RunOutcome, run_scenario
from hil.scenario import Scenario
from plant_emulator.wallclock import WallclockResult, realtime_setup, run_wallclock


def run_scenario_wallclock(scn: Scenario, out_dir: Path, *, channel: str = "vcan0",
                           fifo: bool = False, lock_memory: bool = False,
                           cpu: int | None = None, deadline_frac: float = 0.8) -> RunOutcome:
    rt = realtime_setup(fifo=fifo, lock_memory=lock_memory, cpu=cpu)
    if rt.refused:
        print(f"hil run: wallclock: {rt.text()}", flush=True)
    held: dict[str, WallclockResult] = {}

    def loop(bus: Any, plant: Any, n: int, timeline: Any, record: Any, frames: Any,
             **kw: Any) -> WallclockResult:
        r = run_wallclock(bus, plant, n, timeline, record, frames, period_s=scn.period_s,
                          deadline_frac=deadline_frac,
                          spin_ns=50_000 if any("FIFO" in g for g in rt.granted) else -1,
                          **kw)
        held["r"] = r
        return r

    outcome = run_scenario(scn, out_dir, channel=channel, loop=loop)
    s = outcome.summary
    s["mode"] = "wallclock"
    s["metrics"]["realtime"] = {"granted": rt.granted, "refused": rt.refused}
    s["metrics"]["in_vm"] = os.environ.get("FORCEHIL_IN_VM") == "1"
    if "r" in held:
        s["metrics"]["wallclock"] = held["r"].timing(scn.period_s)
    (out_dir / "summary.json").write_text(json.dumps(s, indent=2, default=str) + "\n")
    return outcome
