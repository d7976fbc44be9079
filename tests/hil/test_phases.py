"""hil.report.phases: a suite's time, summed from the runs' summary.json timings."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from hil.report.phases import phase_table, run_timings


def _summary(d: Path, wall: float, timings: dict[str, float], mtime: float | None = None,
             channel: str = "vcan0") -> None:
    d.mkdir(parents=True)
    f = d / "summary.json"
    f.write_text(json.dumps({"metadata": {"channel": channel},
                             "metrics": {"wall_s": wall, "timings_s": timings}}))
    if mtime is not None:
        os.utime(f, (mtime, mtime))


def test_runs_are_summed_and_earlier_runs_left_out(tmp_path):
    since = time.time() - 5
    _summary(tmp_path / "a", 10.0, {"loop_s": 4.0, "params_s": 1.0, "zeta_s": 0.5})
    _summary(tmp_path / "b" / "probe", 20.0, {"loop_s": 6.0, "specs_s": 2.0}, channel="vcan1")
    _summary(tmp_path / "old", 99.0, {"loop_s": 99.0}, mtime=since - 3600)
    n, wall, spent, buses = run_timings(tmp_path, since)
    assert (n, wall, buses) == (2, 30.0, {"vcan0", "vcan1"})
    assert spent == {"loop_s": 10.0, "params_s": 1.0, "specs_s": 2.0, "zeta_s": 0.5}
    table = phase_table({"predictions": 1.5, "runs": 16.0}, tmp_path, since)
    lines = table.splitlines()
    assert lines[0] == "time: 17.5 s"
    assert "runs: 2, 30.0 s of run time, side by side on 2 buses, of which" in table
    # the runs' phases in the order they happen, unknown ones after
    order = [ln.split()[0] for ln in lines if ln.startswith("    ")]
    assert order == ["params", "loop", "specs", "zeta"]


def test_a_broken_summary_is_skipped_not_fatal(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "summary.json").write_text("{not json")
    _summary(tmp_path / "y", 3.0, {"loop_s": 1.0})
    assert run_timings(tmp_path, 0.0) == (1, 3.0, {"loop_s": 1.0}, {"vcan0"})
