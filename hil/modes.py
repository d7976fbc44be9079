"""The one entry to a run in any mode: the CLI, suites, searches and sweeps call this, so
that none of them chooses a pipeline itself.

- lockstep: hil.run.run_scenario over a bus, the plant answering every tick (virtual time);
- wallclock: the same pipeline with hil.wallclock_run.WallclockLoop pacing the ticks;
- sil: hil.sil.run_sil, the drive's C core in process, no bus.
All three write the same summary.json through hil.outcome.RunRecord.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from hil.outcome import RunOutcome
from hil.scenario import Scenario

if TYPE_CHECKING:
    from hil.live import LiveServer
    from hil.rig import BusConfig

MODES = ("lockstep", "wallclock", "sil")


@dataclass(frozen=True)
class RunTarget:
    """Where a run goes: its mode, and for HIL the bus channel and whose drive."""

    mode: str = "lockstep"
    channel: str = "vcan0"
    drive: str = "spawn"  # spawn: the Linux firmware; external: a drive already on the bus
    node_id: int | None = None  # overrides the scenario's
    # the bus in python-can's terms (hil.rig); None: SocketCAN on ``channel``
    bus: BusConfig | None = None
    expect_board_id: int | None = None  # external drive: the board it must report
    # called as ticks go by (ticks done, ticks planned), HIL only: a suite's live progress
    progress: Callable[[int, int], None] | None = field(default=None, compare=False)
    # --live: the hil.live.LiveServer the run's topics go to as they are written
    live: LiveServer | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")


HIL_DEFAULT = RunTarget()


def run(scn: Scenario, out_dir: Path, target: RunTarget = HIL_DEFAULT) -> RunOutcome:
    if target.node_id is not None:
        scn = dataclasses.replace(scn, node_id=target.node_id)
    if target.mode == "sil":
        from hil.sil import run_sil
        return run_sil(scn, out_dir, live=target.live).outcome
    if target.mode == "wallclock":
        from hil.wallclock_run import run_scenario_wallclock
        return run_scenario_wallclock(scn, out_dir, channel=target.channel,
                                      drive=target.drive, progress=target.progress,
                                      live=target.live, expect_board_id=target.expect_board_id,
                                      bus_cfg=target.bus)
    from hil.run import run_scenario
    return run_scenario(scn, out_dir, channel=target.channel, drive=target.drive,
                        progress=target.progress, live=target.live,
                        expect_board_id=target.expect_board_id, bus_cfg=target.bus)
