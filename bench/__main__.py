"""`python -m bench`: the performance figures, each beside its floor or target, as ratios.

Not timed tests: the machine is shared, so figures are noisy; each is printed with what
it is measured against and written to bench/results.json. Options: --pacing-s (default
60), --mc-cases (default 1000), --quick (pacing 5 s, 100 MC cases).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def plant_step() -> dict[str, float]:
    from hil import sil
    from hil.scenario import load_scenario
    from plant_emulator.physics import Plant

    scn = load_scenario(ROOT / "scenarios/paper/table1/ktn1.0_mn0.8.toml")
    p = Plant(scn.plant_params(), scn.period_s)
    n = 20000
    t = time.perf_counter_ns()
    for _ in range(n):
        p.step(0.01)
    py = (time.perf_counter_ns() - t) / n
    runs = [sil.simulate(scn) for _ in range(7)]
    c = min(r.loop_wall_s for r in runs) / runs[0].n_ticks * 1e9
    return {"python_plant_step_ns": py, "c_plant_plus_core_ns_per_tick": c}


def sil_table1() -> dict[str, float]:
    from hil import sil
    from hil.scenario import load_scenario

    scn = load_scenario(ROOT / "scenarios/paper/table1/ktn1.0_mn0.8.toml")
    walls = []
    for _ in range(7):
        t = time.perf_counter()
        sil.simulate(scn)
        walls.append(time.perf_counter() - t)
    best, med = min(walls), statistics.median(walls)
    return {"sim_s": scn.duration_s, "wall_best_s": best, "wall_median_s": med,
            "realtime_factor_best": scn.duration_s / best,
            "realtime_factor_median": scn.duration_s / med, "target": 200}


def monte_carlo(cases: int) -> dict[str, float]:
    from hil.sil_sweep import run_sweep_sil
    from hil.sweep import load_sweep

    t = time.monotonic()
    sd = load_sweep(ROOT / "scenarios/sweeps/table2_mass_mc.toml")
    sd.cases = sd.cases[:cases]
    parse = time.monotonic() - t
    c0 = os.times()
    s = run_sweep_sil(sd, Path("/tmp") / f"forcehil-bench-mc-{os.getpid()}", 2)
    c1 = os.times()
    cpu = (c1.children_user + c1.children_system) - (c0.children_user + c0.children_system)
    return {"cases": cases, "workers": 2, "parse_s": parse, "run_wall_s": s["wall_s"],
            "total_wall_s": parse + s["wall_s"], "worker_cpu_s": cpu,
            "passed": s["passed"], "target_s": 60}


def pacing(seconds: float) -> dict[str, Any]:
    from plant_emulator.wallclock import pace, realtime_setup

    out: dict[str, Any] = {}
    for name, fifo, spin in (("busy_wait_pinned", False, -1),
                             ("fifo_hybrid_pinned", True, 50_000)):
        pid = os.fork()
        if pid == 0:  # a child, so that SCHED_FIFO and the pinning end with it
            rep = realtime_setup(fifo=fifo, cpu=(os.cpu_count() or 1) - 1, lock_memory=fifo)
            st = pace(int(seconds * 1e4), 1e-4, spin_ns=spin).to_dict()
            st["realtime"] = rep.text()
            Path(f"/tmp/forcehil-bench-pace-{os.getpid()}.json").write_text(json.dumps(st))
            os._exit(0)
        os.waitpid(pid, 0)
        f = Path(f"/tmp/forcehil-bench-pace-{pid}.json")
        out[name] = json.loads(f.read_text())
        f.unlink()
    out["targets"] = {"rate_error_pct": 0.01, "lateness_p99_us": 25, "overrun_pct": 0.1}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench")
    ap.add_argument("--pacing-s", type=float, default=60.0)
    ap.add_argument("--mc-cases", type=int, default=1000)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    if a.quick:
        a.pacing_s, a.mc_cases = 5.0, 100
    res: dict[str, Any] = {"load_average_at_start": os.getloadavg(), "cpus": os.cpu_count()}
    res["plant_step"] = plant_step()
    print("plant step:", json.dumps(res["plant_step"]))
    res["sil_table1"] = sil_table1()
    print("SIL Table 1:", json.dumps(res["sil_table1"]))
    res["monte_carlo_table2"] = monte_carlo(a.mc_cases)
    print("MC Table 2:", json.dumps(res["monte_carlo_table2"]))
    res["pacing_10khz_native"] = pacing(a.pacing_s)
    print("pacing 10 kHz:", json.dumps(res["pacing_10khz_native"]))
    res["vm_lockstep"] = ("not measured by this command: lockstep and the C<->C floor run "
                          "in the VM (see README)")
    res["load_average_at_end"] = os.getloadavg()
    (ROOT / "bench" / "results.json").write_text(json.dumps(res, indent=2) + "\n")
    print(f"load average {res['load_average_at_start']} -> {res['load_average_at_end']} "
          "(2 shared cores: figures are noisy)\nresults: bench/results.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
