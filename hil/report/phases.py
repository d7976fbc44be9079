"""Where a suite's time went: the host's phases and the runs' own (summary.json
metrics.timings_s), printed at the end of `hil suite`."""

from __future__ import annotations

import json
from pathlib import Path

# the runs' phases in the order they happen (hil.run, hil.sil); others follow, sorted
RUN_PHASES = ("start_s", "recorder_start_s", "params_s", "loop_s", "recorder_catch_up_s",
              "specs_s", "trace_s", "trace_finish_s", "other_s")


def run_timings(out: Path, since: float) -> tuple[int, float, dict[str, float], set[str]]:
    """The runs under ``out`` written at or after ``since`` (a wall time): their count,
    wall seconds, summed phases and the buses they ran on."""
    n, wall, spent, buses = 0, 0.0, {}, set()
    for f in sorted(out.rglob("summary.json")):
        if f.stat().st_mtime < since:
            continue  # an earlier invocation's run in the same folder
        try:
            summary = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        metrics = summary.get("metrics") or {}
        buses.add(str((summary.get("metadata") or {}).get("channel", "")))
        n += 1
        wall += float(metrics.get("wall_s") or 0.0)
        for k, v in (metrics.get("timings_s") or {}).items():
            spent[k] = spent.get(k, 0.0) + float(v)
    return n, wall, spent, buses - {""}


def phase_table(host: dict[str, float], out: Path, since: float) -> str:
    """The host's phases, then the runs' phases summed over every run (runs side by side
    on several buses add up to more run seconds than the wall time they took)."""
    total = sum(host.values())
    lines = [f"time: {total:.1f} s"]
    lines += [f"  {k:<22} {v:8.1f} s" for k, v in host.items()]
    n, wall, spent, buses = run_timings(out, since)
    if n:
        par = f", side by side on {len(buses)} buses" if len(buses) > 1 else ""
        lines.append(f"  runs: {n}, {wall:.1f} s of run time{par}, of which")
        order = [k for k in RUN_PHASES if k in spent] + sorted(set(spent) - set(RUN_PHASES))
        lines += [f"    {k.removesuffix('_s'):<20} {spent[k]:8.1f} s" for k in order]
    return "\n".join(lines)
