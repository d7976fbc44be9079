"""A run's record, whatever ran it (lockstep, wall clock, SIL): the verdict rule, the
metadata every mode writes, and summary.json. One home, so that the modes cannot drift."""

from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import plant_emulator
from hil.errors import RunError
from hil.scenario import Scenario
from hil.specs import FAIL, PASS, UNSET, Measurement
from plant_emulator.physics import Plant

ERROR = "ERROR"


@dataclass
class RunOutcome:
    scenario: str
    out_dir: Path
    verdict: str  # PASS, FAIL or ERROR
    measurements: list[Measurement] = field(default_factory=list)
    error: str | None = None
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def exit_code(self) -> int:
        """0 PASS, 1 FAIL; an ERROR its error's own code (a drive that is not there: 31,
        hil.rig), else 2."""
        if self.verdict in ("PASS", "FAIL"):
            return {"PASS": 0, "FAIL": 1}[self.verdict]
        return int(self.summary.get("error_exit_code") or 2)


def verdict_of(error: object | None, measurements: list[Measurement]) -> str:
    """ERROR when the rig broke; FAIL when a spec failed or could not be measured."""
    if error is not None:
        return ERROR
    if any(m.outcome in (FAIL, UNSET) for m in measurements):
        return FAIL
    return PASS


def run_metadata(scn: Scenario, *, mode: str, firmware: str, channel: str, in_vm: bool,
                 **extra: str) -> dict[str, str]:
    """What a trace's metadata and summary.json say of the run, in every mode."""
    return {
        "scenario": scn.name, "scenario_file": str(scn.path),
        "plant_version": plant_emulator.__version__, "firmware": firmware, **extra,
        "channel": channel, "node_id": str(scn.node_id), "period_s": repr(scn.period_s),
        "start_time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "host": platform.node(), "in_vm": str(in_vm).lower(), "mode": mode,
        "overrides": json.dumps(scn.overrides, sort_keys=True),
    }


def plant_warnings(plant: Plant | None) -> list[str]:
    """Physical limits a scenario ran into (the run still counts; the verdict says so)."""
    if plant is None:
        return []
    out = []
    if plant.stroke_hits:
        p = plant.params
        out.append(f"the motor hit a stroke end ({p.stroke_min_m:g} / {p.stroke_max_m:g} m) "
                   f"{plant.stroke_hits} time(s): a hard stop, position clamped")
    if plant.saturated_ticks:
        out.append(f"the amplifier saturated at {plant.params.amp_current_limit_a:g} A for "
                   f"{plant.saturated_ticks} tick(s)")
    return out


@dataclass
class RunRecord:
    """Everything summary.json holds; ``write`` makes it and the outcome."""

    scn: Scenario
    out_dir: Path
    mode: str  # lockstep, wallclock or sil
    metadata: dict[str, str]
    error: RunError | None
    measurements: list[Measurement]
    metrics: dict[str, Any]
    plant: Plant | None
    trace: Path | None
    interrupted: bool = False
    parameters: dict[str, Any] = field(default_factory=dict)  # beyond the scenario's own
    extra: dict[str, Any] = field(default_factory=dict)  # mode-specific top-level keys

    @property
    def verdict(self) -> str:
        return verdict_of(self.error, self.measurements)

    def summary(self) -> dict[str, Any]:
        e = self.error
        scn = self.scn
        return {
            "scenario": scn.name, "scenario_file": str(scn.path), "mode": self.mode,
            "verdict": self.verdict, "error": None if e is None else str(e),
            "error_part": None if e is None else e.part, "interrupted": self.interrupted,
            "error_exit_code": None if e is None else int(getattr(e, "exit_code", 2)),
            "parameters": {"plant": vars(scn.plant), "firmware": scn.firmware,
                           "duration_s": scn.duration_s, "node_id": scn.node_id,
                           **self.parameters},
            "metadata": self.metadata,
            "measurements": [m.to_dict() for m in self.measurements],
            "metrics": {"ideal_force_n": scn.ideal_force_n(),
                        "stroke_hits": None if self.plant is None else self.plant.stroke_hits,
                        "saturated_ticks": None if self.plant is None
                        else self.plant.saturated_ticks, **self.metrics},
            "warnings": scn.notes + plant_warnings(self.plant),
            "trace": None if self.trace is None else str(self.trace),
            **self.extra,
        }

    def write(self) -> RunOutcome:
        s = self.summary()
        (self.out_dir / "summary.json").write_text(json.dumps(s, indent=2, default=str) + "\n")
        return RunOutcome(self.scn.name, self.out_dir, s["verdict"], self.measurements,
                          s["error"], s)
