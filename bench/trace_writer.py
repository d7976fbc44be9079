"""`python -m bench.trace_writer`: a traced SIL run of Table 1 (20 s simulated by default),
whole run, and the trace writer's messages per second.

The prediction is prepared once before (it is cached by digest: the model is not the run's
cost); each round is `hil run --mode sil` in process: set-up, C loop, specs, frames and
trace.mcap, summary.json. Options: --duration-s (default 20), --rounds (default 3).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios/paper/table1/ktn1.0_mn1.0.toml"
TARGET = 50  # issue #14: a traced 20 s SIL run of Table 1 at 50x real time, whole run


def measure(duration_s: float = 20.0, rounds: int = 3) -> dict[str, Any]:
    from hil import predictions, sil
    from hil.scenario import load_scenario

    scn = load_scenario(SCENARIO, {"scenario.duration_s": duration_s})
    d = Path(tempfile.mkdtemp(prefix="forcehil-bench-trace-"))
    pred = predictions.prepare(scn, d)
    sil.simulate(scn)  # loads the library
    runs = []
    for i in range(rounds):
        cpu = time.process_time()
        sil.run_sil(scn, d / f"run{i}", trace=True, prediction=pred)
        cpu = time.process_time() - cpu
        m = json.loads((d / f"run{i}" / "summary.json").read_text())["metrics"]
        t = m["timings_s"]
        runs.append({"wall_s": m["wall_s"], "realtime_factor": m["realtime_factor"],
                     "loop_realtime_factor": m["loop_realtime_factor"],
                     "trace_s": t["trace_s"], "messages": m["trace_messages"],
                     "messages_per_s": m["trace_messages"] / t["trace_s"],
                     "trace_bytes": (d / f"run{i}" / "trace.mcap").stat().st_size,
                     # CPU seconds of the process: on a contended machine, the part of
                     # the wall time it was running
                     "cpu_s": cpu, "cpu_realtime_factor": duration_s / cpu})
    return {"scenario": scn.name, "sim_s": duration_s, "ticks": scn.n_ticks, "target": TARGET,
            "runs": runs,
            "realtime_factor_median": statistics.median(r["realtime_factor"] for r in runs),
            "cpu_realtime_factor_median": statistics.median(r["cpu_realtime_factor"]
                                                            for r in runs),
            "load_average": os.getloadavg(),
            "messages_per_s_median": statistics.median(r["messages_per_s"] for r in runs)}


def report(r: dict[str, Any]) -> str:
    best = max(r["runs"], key=lambda x: x["realtime_factor"])
    return (f"traced SIL Table 1 ({r['scenario']}, {r['sim_s']:g} s simulated, "
            f"{len(r['runs'])} rounds): whole run median {r['realtime_factor_median']:.1f}x "
            f"real time (target {r['target']}x; best {best['realtime_factor']:.1f}x, wall "
            f"{best['wall_s']:.3f} s; the C loop alone {best['loop_realtime_factor']:.0f}x)\n"
            f"  by CPU time: median {r['cpu_realtime_factor_median']:.1f}x (best run "
            f"{best['cpu_s']:.3f} CPU s; load average {r['load_average'][0]:.1f})\n"
            f"  trace writer: median {r['messages_per_s_median'] / 1e6:.2f} M messages/s "
            f"({best['messages']} messages, {best['trace_bytes'] / 1e6:.1f} MB, "
            f"trace {best['trace_s']:.3f} s)")


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.trace_writer")
    ap.add_argument("--duration-s", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    print(report(measure(a.duration_s, a.rounds)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
