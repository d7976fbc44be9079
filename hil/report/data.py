"""A suite's output folder as the report reads it: suite.json plus each run's files."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from hil.errors import HilError
from hil.predictions import PREDICTION_FILE
from hil.scenario import Scenario
from hil.signals import RunSignals

# the paper's Table 1 grid in scenario names: table1_ktn0.8_mn1.2
_NAME_RATIOS = re.compile(r"ktn(?P<ktn>\d+(?:\.\d+)?)_mn(?P<mn>\d+(?:\.\d+)?)")

STEP, CHIRP, OTHER = "step", "chirp", "other"


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def _num(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


@dataclass
class RunData:
    name: str
    verdict: str
    error: str | None
    out_dir: Path
    measurements: list[dict[str, Any]]
    summary: dict[str, Any] = field(default_factory=dict)
    prediction: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)  # why a figure lacks this run

    @property
    def trace_path(self) -> Path:
        return self.out_dir / "trace.mcap"

    @property
    def firmware(self) -> dict[str, Any]:
        fw = self.summary.get("parameters", {}).get("firmware")
        if fw:
            return dict(fw)
        scn = self.scenario
        return {} if scn is None else dict(scn.firmware)

    @property
    def plant(self) -> dict[str, Any]:
        pl = self.summary.get("parameters", {}).get("plant")
        if pl:
            return dict(pl)
        scn = self.scenario
        return {} if scn is None else dict(vars(scn.plant))

    def _ratio(self, fw_key: str, plant_key: str, name_key: str) -> float | None:
        a, b = _num(self.firmware.get(fw_key)), _num(self.plant.get(plant_key))
        if a is not None and b:
            return round(a / b, 3)
        m = _NAME_RATIOS.search(self.name)
        return None if m is None else float(m.group(name_key))

    @property
    def ktn_ratio(self) -> float | None:
        """Ktn_rfob / Kt (the figure of Figs. 5-7)."""
        return self._ratio("kt_rfob_n_per_a", "kt_n_per_a", "ktn")

    @property
    def mn_ratio(self) -> float | None:
        """Mn_rfob / M (the curve within a figure)."""
        return self._ratio("mass_rfob_kg", "mass_kg", "mn")

    @property
    def lead(self) -> bool:
        return bool(_num(self.firmware.get("lead_enabled")) or 0)

    @cached_property
    def _trace(self) -> tuple[RunSignals | None, Scenario | None]:
        from hil.trace.model import open_trace
        from hil.trace.rejudge import load_check_scenario, trace_signals

        if not self.trace_path.exists():
            self.notes.append("no trace.mcap")
            return None, None
        try:
            trace = open_trace(self.trace_path)
            sig = trace_signals(trace)
        except HilError as e:
            self.notes.append(f"trace unreadable: {e}")
            return None, None
        try:
            scn = load_check_scenario(trace, None)
        except HilError as e:  # the signals still plot; only the model overlay is lost
            self.notes.append(f"no scenario in the trace: {e}")
            scn = None
        return sig, scn

    @property
    def signals(self) -> RunSignals | None:
        return self._trace[0]

    @property
    def scenario(self) -> Scenario | None:
        return self._trace[1]

    @property
    def kind(self) -> str:
        """What the run excites: a force chirp (Fig. 8), a force step (Figs. 5-7, 13-15)."""
        scn = self.scenario
        if scn is not None:  # the timeline says it; spec kinds only when it is unknown
            events = {e.kind for e in scn.events}
            return CHIRP if "force_chirp" in events else STEP if "force" in events else OTHER
        kinds = {m.get("kind") for m in self.measurements}
        if kinds & {"resonance_frequency", "resonance_peak"}:
            return CHIRP
        if kinds & {"settling_time", "overshoot", "steady_state"}:
            return STEP
        return OTHER

    def measurement(self, kind: str) -> dict[str, Any] | None:
        return next((m for m in self.measurements if m.get("kind") == kind), None)

    def prediction_value(self, key: str) -> float | None:
        return None if self.prediction is None else _num(self.prediction.get(key))

    def phase_margins(self) -> dict[str, float | None]:
        """Predicted (sampled model) phase margins of L1-L3, from prediction.json."""
        full = (self.prediction or {}).get("full", {})
        margins = full.get("sampled", {}).get("margins", {}) if isinstance(full, dict) else {}
        return {loop: _num(m.get("phase_margin_deg")) for loop, m in margins.items()}


@dataclass
class SuiteData:
    path: Path
    name: str
    verdict: str
    runs: list[RunData]
    checks: list[dict[str, Any]]
    search: dict[str, Any] | list[dict[str, Any]] | None = None  # hil.search results
    description: str = ""


def _run_dir(suite_dir: Path, name: str, recorded: str | None) -> Path:
    """The run's folder: as recorded when it exists here, else beside suite.json (a
    folder copied from CI or the VM keeps its layout, not its absolute paths)."""
    if recorded:
        p = Path(recorded)
        for cand in (p, suite_dir / p, suite_dir / p.name):
            if (cand / "summary.json").exists():
                return cand
    return suite_dir / name


def load_suite_dir(suite_dir: Path) -> SuiteData:
    f = suite_dir / "suite.json"
    data = _read_json(f)
    if data is None:
        raise HilError(f"{f}: missing or not a JSON object (not a suite output folder?)")
    runs = []
    for name, r in (data.get("runs") or {}).items():
        out = _run_dir(suite_dir, name, r.get("out_dir"))
        summary = _read_json(out / "summary.json") or {}
        meas = r.get("measurements")
        if meas is None:
            meas = summary.get("measurements", [])
        runs.append(RunData(name=name, verdict=str(r.get("verdict", summary.get("verdict", "?"))),
                            error=r.get("error", summary.get("error")), out_dir=out,
                            measurements=list(meas), summary=summary,
                            prediction=_read_json(out / PREDICTION_FILE)))
    return SuiteData(path=suite_dir, name=str(data.get("suite", suite_dir.name)),
                     verdict=str(data.get("verdict", "?")), runs=runs,
                     checks=list(data.get("checks") or []),
                     search=data.get("searches") or data.get("search"),
                     description=str(data.get("description", "")))
