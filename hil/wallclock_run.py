"""`hil run --mode wallclock`: a HIL run whose plant paces ticks by the clock.

The run is hil.run.run_scenario with WallclockLoop as its tick loop; the timing (latency,
lateness, misses, overruns, what real-time settings were granted) goes into summary.json's
metrics. Latency reaches the specs as the signal latency_us (spec kinds latency_p99,
missed_per_s). Numbers taken inside the test VM (software emulation) say only that the
loop works, not how fast a real rig would be.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.outcome import RunOutcome
from hil.run import run_scenario
from hil.scenario import Scenario
from plant_emulator.lockstep import Bus, Frame, TickRecord
from plant_emulator.physics import Plant
from plant_emulator.timeline import Timeline
from plant_emulator.wallclock import WallclockResult, realtime_setup, run_wallclock

if TYPE_CHECKING:
    from hil.live import LiveServer
    from hil.rig import BusConfig


class WallclockLoop:
    """Ticks on the clock's period, whether or not the drive answered in time."""

    mode = "wallclock"

    def __init__(self, period_s: float, *, fifo: bool = False, lock_memory: bool = False,
                 cpu: int | None = None, deadline_frac: float = 0.8) -> None:
        self.period_s = period_s
        self.deadline_frac = deadline_frac
        self.rt = realtime_setup(fifo=fifo, lock_memory=lock_memory, cpu=cpu)
        self.result: WallclockResult | None = None

    def __call__(self, bus: Bus, plant: Plant, n: int, timeline: Timeline,
                 record: TickRecord, frames: list[Frame], **kw: Any) -> WallclockResult:
        self.result = run_wallclock(
            bus, plant, n, timeline, record, frames, period_s=self.period_s,
            deadline_frac=self.deadline_frac,
            spin_ns=50_000 if any("FIFO" in g for g in self.rt.granted) else -1, **kw)
        return self.result

    def metrics(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "realtime": {"granted": self.rt.granted, "refused": self.rt.refused},
            "in_vm": os.environ.get("FORCEHIL_IN_VM") == "1"}
        if self.result is not None:
            out["wallclock"] = self.result.timing(self.period_s)
        return out


def run_scenario_wallclock(scn: Scenario, out_dir: Path, *, channel: str = "vcan0",
                           fifo: bool = False, lock_memory: bool = False,
                           cpu: int | None = None, deadline_frac: float = 0.8,
                           drive: str = "spawn",
                           progress: Callable[[int, int], None] | None = None,
                           live: LiveServer | None = None,
                           expect_board_id: int | None = None,
                           bus_cfg: BusConfig | None = None) -> RunOutcome:
    loop = WallclockLoop(scn.period_s, fifo=fifo, lock_memory=lock_memory, cpu=cpu,
                         deadline_frac=deadline_frac)
    if loop.rt.refused:
        print(f"hil run: wallclock: {loop.rt.text()}", flush=True)
    return run_scenario(scn, out_dir, channel=channel, loop=loop, drive=drive,
                        progress=progress, live=live, expect_board_id=expect_board_id,
                        bus_cfg=bus_cfg)
