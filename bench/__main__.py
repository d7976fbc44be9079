"""`python -m bench`: the performance figures, each beside its floor or target, as ratios.

Not timed tests: the machine is shared, so figures are noisy; each is printed with what
it is measured against and written to bench/results.json, with the load average. Options:
--pacing-s (default 60), --mc-cases (default 1000), --quick (pacing 5 s, 100 MC cases).

SIL Table 1 is given at four scopes (the C loop alone; + set-up; + specs and summary.json,
what a sweep case costs; + the trace), the Monte Carlo with the workers' CPU time and
their run-queue wait (time queued behind other work on the shared cores). Pacing runs in
a pinned child: busy-wait at normal priority, then SCHED_FIFO sleep-then-spin
(plant_emulator.wallclock.hybrid_spin_ns) at 10 kHz and at 18 kHz (the stretch goal),
each with the load average around it and the hypervisor's steal time on that CPU.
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


def _walls(fn: Any, n: int) -> tuple[float, float, float | None]:
    """Best and median wall seconds of n calls, and the median CPU seconds."""
    walls, cpus = [], []
    for _ in range(n):
        t, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return min(walls), statistics.median(walls), statistics.median(cpus)


def sil_table1() -> dict[str, Any]:
    """Simulated / wall time of one Table 1 run, at four scopes, each stated."""
    import tempfile

    from hil import predictions, sil
    from hil.scenario import load_scenario

    scn = load_scenario(ROOT / "scenarios/paper/table1/ktn1.0_mn0.8.toml")
    d = Path(tempfile.mkdtemp(prefix="forcehil-bench-sil-"))
    pred = predictions.prepare(scn, d)  # cached by digest: the model is not SIL's cost
    sil.simulate(scn)  # loads the library
    loops = [sil.simulate(scn).loop_wall_s for _ in range(15)]
    scopes = {
        "loop": None,
        "simulate": lambda: sil.simulate(scn),
        "run_no_trace": lambda: sil.run_sil(scn, d / "run", trace=False, prediction=pred),
        "run_with_trace": lambda: sil.run_sil(scn, d / "run", trace=True, prediction=pred),
    }
    out: dict[str, Any] = {
        "scenario": scn.name, "sim_s": scn.duration_s, "ticks": scn.n_ticks, "target": 200,
        "scopes": {
            "loop": "sil_run_block only: C core + C plant, no set-up",
            "simulate": "+ set-up: plant (2 expm), timeline, core instance, arrays",
            "run_no_trace": "+ specs and summary.json: what a sweep case does",
            "run_with_trace": "+ synthesized frames and trace.mcap (hil run --mode sil)"}}
    for name, fn in scopes.items():
        if fn is None:
            best, med, cpu = min(loops), statistics.median(loops), None
        else:
            best, med, cpu = _walls(fn, 3 if name == "run_with_trace" else 15)
        out[name] = {"wall_best_s": best, "wall_median_s": med, "cpu_median_s": cpu,
                     "realtime_factor_best": scn.duration_s / best,
                     "realtime_factor_median": scn.duration_s / med}
    return out


def monte_carlo(cases: int) -> dict[str, Any]:
    from hil.sil_sweep import run_sweep_sil
    from hil.sweep import load_sweep

    la0 = os.getloadavg()
    t = time.monotonic()
    sd = load_sweep(ROOT / "scenarios/sweeps/table2_mass_mc.toml")
    sd.cases = sd.cases[:cases]
    parse = time.monotonic() - t
    s = run_sweep_sil(sd, Path("/tmp") / f"forcehil-bench-mc-{os.getpid()}", 2)
    # measured inside each worker, per case: computing, and queued behind other work
    return {"cases": cases, "workers": 2, "parse_s": parse, "run_wall_s": s["wall_s"],
            "total_wall_s": parse + s["wall_s"], "worker_cpu_s": s["worker_cpu_s"],
            "worker_runqueue_wait_s": s["worker_runqueue_wait_s"],
            "cpu_per_case_ms": 1e3 * s["worker_cpu_s"] / max(cases, 1),
            "passed": s["passed"], "target_s": 60, "load_average_before": la0,
            "load_average_after": os.getloadavg()}


def _steal_ticks(cpu: int) -> int:
    for line in Path("/proc/stat").read_text().splitlines():
        f = line.split()
        if f[0] == f"cpu{cpu}":
            return int(f[8])
    return 0


def pacing(seconds: float) -> dict[str, Any]:
    import resource

    from plant_emulator.wallclock import (
        hybrid_spin_ns,
        pace,
        quietest_cpu,
        realtime_setup,
        rt_throttling,
    )

    cpu = quietest_cpu()  # the CPU that serves the fewest device interrupts
    out: dict[str, Any] = {"rt_throttling": rt_throttling(), "cpu": cpu}
    for name, fifo, hz in (("busy_wait_pinned_10khz", False, 10_000),
                           ("fifo_hybrid_pinned_10khz", True, 10_000),
                           ("fifo_hybrid_pinned_18khz", True, 18_000)):
        period = 1.0 / hz
        spin = hybrid_spin_ns(period) if fifo else -1
        la0, st0 = os.getloadavg(), _steal_ticks(cpu)
        pid = os.fork()
        if pid == 0:  # a child, so that SCHED_FIFO and the pinning end with it
            rep = realtime_setup(fifo=fifo, cpu=cpu, lock_memory=fifo)
            st = pace(round(seconds * hz), period, spin_ns=spin).to_dict()
            ru = resource.getrusage(resource.RUSAGE_SELF)
            st.update({"realtime": rep.text(), "spin_us": spin / 1e3 if spin >= 0 else None,
                       "involuntary_switches": ru.ru_nivcsw})
            Path(f"/tmp/forcehil-bench-pace-{os.getpid()}.json").write_text(json.dumps(st))
            os._exit(0)
        os.waitpid(pid, 0)
        f = Path(f"/tmp/forcehil-bench-pace-{pid}.json")
        st = json.loads(f.read_text())
        f.unlink()
        # steal: time the hypervisor ran something else on this virtual CPU (USER_HZ)
        st.update({"load_average_before": la0, "load_average_after": os.getloadavg(),
                   "steal_ms_on_cpu": (_steal_ticks(cpu) - st0) * 1000 / os.sysconf(
                       "SC_CLK_TCK")})
        out[name] = st
        print(f"  {name}: " + ", ".join(
            f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in st.items()),
            flush=True)
    out["targets"] = {"rate_error_pct": 0.01, "lateness_p99_us": 25, "overrun_pct": 0.1}
    return out


def _line(title: str, d: dict[str, Any]) -> str:
    return f"{title}: {json.dumps(d)}"


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench")
    ap.add_argument("--pacing-s", type=float, default=60.0)
    ap.add_argument("--mc-cases", type=int, default=1000)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    if a.quick:
        a.pacing_s, a.mc_cases = 5.0, 100
    res: dict[str, Any] = {"load_average_at_start": os.getloadavg(), "cpus": os.cpu_count()}
    print(f"load average {res['load_average_at_start']}, {res['cpus']} CPUs", flush=True)
    res["plant_step"] = plant_step()
    print(_line("plant step", res["plant_step"]), flush=True)
    res["sil_table1"] = sil_table1()
    t1 = res["sil_table1"]
    print(f"SIL Table 1 ({t1['scenario']}, {t1['sim_s']:g} s simulated, target "
          f"{t1['target']}x), simulated / wall time:")
    for k, what in t1["scopes"].items():
        v = t1[k]
        print(f"  {k:15} best {v['realtime_factor_best']:8.1f}x  median "
              f"{v['realtime_factor_median']:8.1f}x  (wall best {v['wall_best_s'] * 1e3:.2f} ms"
              f", median {v['wall_median_s'] * 1e3:.2f} ms; cpu median "
              + ("-" if v["cpu_median_s"] is None else f"{v['cpu_median_s'] * 1e3:.2f} ms")
              + f")  {what}")
    from bench import trace_writer  # the traced 20 s SIL run, whole run; writer messages/s
    res["trace_writer"] = trace_writer.measure()
    print(trace_writer.report(res["trace_writer"]), flush=True)
    res["monte_carlo_table2"] = monte_carlo(a.mc_cases)
    print(_line("MC Table 2", res["monte_carlo_table2"]))
    print("pacing (native, pinned, each in a child process):", flush=True)
    res["pacing_native"] = pacing(a.pacing_s)
    print(f"  on CPU {res['pacing_native']['cpu']}; {res['pacing_native']['rt_throttling']}")
    from bench import vm_lockstep  # lockstep over vcan beside the C <-> C floor (in the VM)
    res["vm_lockstep"] = vm_lockstep.measure()
    print(vm_lockstep.report(res["vm_lockstep"]), flush=True)
    from bench import recorder_bench  # 20,000 frames/s into the recorder (in the VM)
    res["recorder_20k"] = recorder_bench.measure()
    print(recorder_bench.report(res["recorder_20k"]), flush=True)
    res["load_average_at_end"] = os.getloadavg()
    (ROOT / "bench" / "results.json").write_text(json.dumps(res, indent=2) + "\n")
    print(f"load average {res['load_average_at_start']} -> {res['load_average_at_end']} "
          "(2 shared cores: figures are noisy)\nresults: bench/results.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
