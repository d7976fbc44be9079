"""Lockstep ticks/s over vcan: the Python plant against the C firmware, beside the C floor.

`python -m bench.vm_lockstep [--ticks N] [--rounds R] [--no-pin]` prints, per round and
as medians, the ticks/s of

- ``c_floor``: lockstep_peer plant <-> lockstep_peer pong (C <-> C, a drive with no work);
- ``c_plant_firmware``: lockstep_peer plant <-> forcehil-fw (what a C plant would get);
- ``python_bare``: plant_emulator.lockstep.run_lockstep <-> forcehil-fw, no recorder
  (quiet ticks in its C block, plant_emulator.lockstep_c, and the socket taking in only
  ACTUATION and STATUS, as `hil run` has them);
- ``python_bare_python_tick``: the same with every tick in Python (use_c=False);
- ``python_bare_pycan``: every tick through python-can's Bus (PyCanSocket), the path of
  every interface but SocketCAN;
- ``python_bare_all_drive_frames``: python_bare with the plant's socket taking in every
  drive message (the telemetry too, whose every frame wakes the plant);
- ``python_hil_run``: hil.run.run_scenario (recorder and trace, as `hil run` does),

and their ratios to the floor. Where the host has no vcan it re-runs itself in the VM
(hil.vcan), where only the ratios mean something (TCG is 15-30x slower than native).
Every process of a round is pinned to one CPU: lockstep is a chain of wake-ups, and a
wake-up across CPUs costs more than the tick (say --no-pin to see that). The machine is
shared, so figures are noisy; rounds interleave the four so that load hits them alike.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios/paper/table1/ktn1.0_mn0.8.toml"
PEER = ROOT / "build/fw/lockstep_peer"
CHANNEL = "vcan0"
FIGURES = ("c_floor", "c_plant_firmware", "python_bare", "python_bare_python_tick",
           "python_bare_pycan", "python_bare_all_drive_frames", "python_hil_run")


class BenchError(Exception):
    pass


def _in_vm() -> bool:
    return os.environ.get("FORCEHIL_IN_VM") == "1"


def _peer(args: list[str], timeout_s: float) -> dict[str, Any]:
    r = subprocess.run([str(PEER), *args], capture_output=True, text=True, timeout=timeout_s)
    if r.returncode != 0:
        raise BenchError(f"lockstep_peer {' '.join(args)}: exit {r.returncode}: "
                         f"{r.stderr.strip()}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def _c_floor(ticks: int, timeout_ms: int) -> tuple[float, float]:
    pong = subprocess.Popen([str(PEER), "pong", "--channel", CHANNEL, "--idle-exit-ms",
                             str(timeout_ms)], stdout=subprocess.PIPE, text=True)
    try:
        assert pong.stdout is not None
        if "ready" not in pong.stdout.readline():
            raise BenchError("lockstep_peer pong did not start")
        res = _peer(["plant", "--channel", CHANNEL, "--ticks", str(ticks),
                     "--timeout-ms", str(timeout_ms)], timeout_ms / 1e3 + ticks / 50)
    finally:
        pong.kill()
        pong.wait()
    return float(res["ticks_per_s"]), float(res["cpu_us_per_tick"])


def _firmware(log: Path) -> Any:
    from hil.firmware import FirmwareProcess, firmware_path

    # a long watchdog: the benchmark's own pauses between phases must not fault the drive
    return FirmwareProcess(firmware_path(build=False),
                           ["--channel", CHANNEL, "--watchdog-timeout-ms", "60000"], log)


def _c_plant_firmware(ticks: int, timeout_ms: int, tmp: Path) -> tuple[float, float]:
    fw = _firmware(tmp / "fw_c.log")
    try:
        res = _peer(["plant", "--channel", CHANNEL, "--ticks", str(ticks), "--enable",
                     "--wait-idle-ms", "60000", "--timeout-ms", str(timeout_ms)],
                    60 + ticks / 50)
    finally:
        fw.stop()
    return float(res["ticks_per_s"]), float(res["cpu_us_per_tick"])


def _python_bare(ticks: int, ack_timeout_s: float, tmp: Path, use_c: bool = True,
                 rx: tuple[str, ...] | None = None, pycan: bool = False) -> tuple[float, float]:
    from hil.scenario import load_scenario
    from plant_emulator.lockstep import LOOP_RX_MESSAGES, Bus, TickRecord, run_lockstep
    from plant_emulator.physics import Plant

    scn = load_scenario(SCENARIO)
    bus = Bus(CHANNEL, scn.node_id, rx or LOOP_RX_MESSAGES, pycan=pycan)
    fw = _firmware(tmp / "fw_py.log")
    try:
        bus.wait_status(1, 60.0, alive=fw.why_dead)  # IDLE
        plant = Plant(scn.plant_params(), scn.period_s)
        c0 = os.times()
        res = run_lockstep(bus, plant, ticks, scn.timeline(), TickRecord(), [],
                           ack_timeout_s=ack_timeout_s, alive=fw.why_dead, use_c=use_c)
        c1 = os.times()
    finally:
        fw.stop()
        bus.close()
    if res.error is not None:
        raise BenchError(f"python plant: {res.error}")
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    return res.ticks_done / res.wall_s, cpu / max(res.ticks_done, 1) * 1e6


def _python_hil_run(ticks: int, tmp: Path) -> float:
    from hil.run import run_scenario
    from hil.scenario import load_scenario

    scn = load_scenario(SCENARIO)
    # the same run without specs: the benchmark times the loop, not the evaluation
    scn = dataclasses.replace(scn, duration_s=ticks * scn.period_s, specs=[])
    out = run_scenario(scn, tmp / "run", channel=CHANNEL, quiet=True)
    m = out.summary["metrics"]
    if out.summary["error"] is not None or not m["ticks_per_s"]:
        raise BenchError(f"hil run: {out.summary['error']}")
    return float(m["ticks_per_s"])


def measure_here(ticks: int, rounds: int, pin: bool = True) -> dict[str, Any]:
    """The figures on this machine's vcan0 (natively or inside the VM)."""
    from plant_emulator.lockstep import DRIVE_MESSAGES

    if not Path(f"/sys/class/net/{CHANNEL}").exists():
        raise BenchError(f"{CHANNEL} does not exist here")
    if not PEER.exists():
        raise BenchError(f"{PEER.relative_to(ROOT)} is missing (cmake --build build/fw)")
    cpus = sorted(os.sched_getaffinity(0))
    if pin:
        os.sched_setaffinity(0, {cpus[0]})  # children (firmware, peers, recorder) inherit it
    timeout_ms = 10000 if _in_vm() else 2000
    per: dict[str, list[float]] = {k: [] for k in FIGURES}
    cpu: dict[str, list[float]] = {k: [] for k in FIGURES[:-1]}
    with tempfile.TemporaryDirectory(prefix="forcehil-bench-lockstep-") as d:
        tmp = Path(d)
        for r in range(rounds):
            for k, (tps, c) in (
                    ("c_floor", _c_floor(ticks, timeout_ms)),
                    ("c_plant_firmware", _c_plant_firmware(ticks, timeout_ms, tmp)),
                    ("python_bare", _python_bare(ticks, timeout_ms / 1e3, tmp)),
                    ("python_bare_python_tick",
                     _python_bare(ticks, timeout_ms / 1e3, tmp, use_c=False)),
                    ("python_bare_pycan", _python_bare(ticks, timeout_ms / 1e3, tmp, pycan=True)),
                    ("python_bare_all_drive_frames",
                     _python_bare(ticks, timeout_ms / 1e3, tmp, rx=DRIVE_MESSAGES))):
                per[k].append(tps)
                cpu[k].append(c)
            per["python_hil_run"].append(_python_hil_run(ticks, tmp))
            print(f"round {r + 1}/{rounds}: " + ", ".join(
                f"{k} {v[-1]:.0f}" for k, v in per.items()) + " ticks/s", flush=True)
    med = {k: statistics.median(v) for k, v in per.items()}
    # ratios of the medians, and the same-round ratios (load varies between rounds)
    floor = med["c_floor"]
    ratios = {f"{k}_over_c_floor": med[k] / floor for k in FIGURES[1:]}
    ratios["python_bare_over_c_plant_firmware"] = med["python_bare"] / med["c_plant_firmware"]
    same_round = {k: [p / f for p, f in zip(per[k], per["c_floor"], strict=True)]
                  for k in FIGURES[1:]}
    return {
        "where": "vm (TCG)" if _in_vm() else "native",
        "ticks_per_round": ticks, "rounds": rounds,
        "pinned_cpu": cpus[0] if pin else None,
        "ticks_per_s_median": med, "ticks_per_s_rounds": per, "ratios": ratios,
        # the plant process's own CPU (user + system) per tick: less noisy than ticks/s
        "plant_cpu_us_per_tick_median": {k: statistics.median(v) for k, v in cpu.items()},
        "over_c_floor_per_round": same_round,
        "over_c_floor_median_of_rounds": {k: statistics.median(v)
                                          for k, v in same_round.items()},
        "target_python_over_c_floor": 0.5, "target_native_ticks_per_s": 50000,
        "load_average": os.getloadavg(),  # inside the VM: the guest's
    }


def measure(ticks: int | None = None, rounds: int = 3, pin: bool = True) -> dict[str, Any]:
    """The figures; in the VM (re-running this module there) when the host has no vcan."""
    from hil.vcan import choose_mode, exec_command, native_interfaces

    if ticks is None:
        ticks = 4000 if _in_vm() or choose_mode(1)[0] == "vm" else 50000
    if _in_vm() or Path(f"/sys/class/net/{CHANNEL}").exists():
        return measure_here(ticks, rounds, pin)
    mode, why = choose_mode(1)
    if mode == "native":
        with native_interfaces([CHANNEL]):
            return measure_here(ticks, rounds, pin)
    if mode == "none":
        raise BenchError(why)
    out_dir = ROOT / "build" / "bench"
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / "vm_lockstep.json"
    out.unlink(missing_ok=True)
    argv = [sys.executable, "-m", "bench.vm_lockstep", "--ticks", str(ticks),
            "--rounds", str(rounds), "--json", str(out)]
    if not pin:
        argv.append("--no-pin")
    t = time.monotonic()
    load0 = os.getloadavg()
    rc = exec_command(argv, n_interfaces=1, writable=[out_dir], cwd=ROOT)
    if rc != 0 or not out.exists():
        raise BenchError(f"the benchmark in the VM failed (exit {rc})")
    res: dict[str, Any] = json.loads(out.read_text())
    res["vm_wall_s"] = time.monotonic() - t
    res["host_load_average"] = [load0, os.getloadavg()]
    return res


def report(res: dict[str, Any]) -> str:
    med, rat = res["ticks_per_s_median"], res["ratios"]
    lines = [f"lockstep over vcan ({res['where']}, {res['rounds']} rounds of "
             f"{res['ticks_per_round']} ticks, pinned cpu {res['pinned_cpu']}, "
             f"load {', '.join(f'{x:.2f}' for x in res['load_average'])}"
             + (f", host load {res['host_load_average'][0][0]:.2f} -> "
                f"{res['host_load_average'][1][0]:.2f}" if "host_load_average" in res else "")
             + "):"]
    pc = res["plant_cpu_us_per_tick_median"]
    for k in FIGURES:
        ratio = "" if k == "c_floor" else (
            f"  {rat[f'{k}_over_c_floor']:.2f} of the floor (rounds: "
            + ", ".join(f"{x:.2f}" for x in res["over_c_floor_per_round"][k]) + ")")
        c = f", plant CPU {pc[k]:.0f} us/tick" if k in pc else ""
        lines.append(f"  {k:24s} {med[k]:6.0f} ticks/s{c}{ratio}")
    lines.append(f"  target: python_bare >= {res['target_python_over_c_floor']} of the floor "
                 "(medians; the rounds' own ratios show the noise)")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.vm_lockstep")
    ap.add_argument("--ticks", type=int, default=None,
                    help="ticks per figure and round (default 4000 in the VM, 50000 natively)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-pin", action="store_true", help="leave the processes unpinned")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    a = ap.parse_args()
    if a.ticks is not None and a.ticks < 100:
        ap.error(f"--ticks must be >= 100, got {a.ticks}")
    if a.rounds < 1:
        ap.error(f"--rounds must be >= 1, got {a.rounds}")
    try:
        res = measure(a.ticks, a.rounds, pin=not a.no_pin)
    except BenchError as e:
        print(f"bench.vm_lockstep: {e}", file=sys.stderr)
        return 1
    if a.json is not None:
        a.json.write_text(json.dumps(res, indent=2) + "\n")
    if not (_in_vm() and a.json is not None):  # the host prints what the VM measured
        print(report(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
