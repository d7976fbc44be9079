"""Verdict tables for the terminal."""

from __future__ import annotations

import protocols
from hil.outcome import RunOutcome
from hil.suite import CheckResult
from hil.textfmt import table, value_text


def verdict_table(outcomes: list[RunOutcome]) -> str:
    rows = [["scenario", "spec", "measured", "limit", "verdict"]]
    for o in outcomes:
        if o.error:
            rows.append([o.scenario, "(rig)", "-", "-", f"ERROR: {o.error}"])
        for m in o.measurements:
            rows.append([o.scenario, m.name, value_text(m.value, m.unit), m.limit or "-",
                         m.outcome])
    loads = [line for o in outcomes if (line := bus_load(o))]
    return table(rows) + "".join("\n" + line for line in loads)


def bus_load(o: RunOutcome) -> str | None:
    """What the run put on the bus per tick, and the bitrate that takes at worst-case bit
    stuffing (the bitrate check's rule): None for a run without a bus (SIL)."""
    bus = o.summary.get("bus") or {}
    ticks = (o.summary.get("metrics") or {}).get("ticks")
    period = ((o.summary.get("parameters") or {}).get("firmware") or {}).get("period_s")
    frames = bus.get("frames_recorded")
    if not ticks or not period or frames is None:
        return None
    per_tick = frames / ticks
    bits = per_tick * protocols.CLASSIC_FRAME_MAX_BITS
    return (f"bus load {o.scenario}: {per_tick:.2f} frames a tick, at most {bits:.0f} bits: "
            f"{bits / period / 1e6:.2f} Mbit/s at {period * 1e6:g} us a tick")


def checks_table(checks: list[CheckResult]) -> str:
    rows = [["suite check", "spec", "values", "verdict"]]
    for c in checks:
        rows.append([c.name, c.spec, c.detail, c.outcome])
    return table(rows)
