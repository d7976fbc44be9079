"""`python -m bench.run_memory`: the peak memory of SIL runs of growing duration.

Each run is `hil.sil.run_sil` of bench/long_run.toml (Table 1's step, held) in a child
process, without a trace by default: the process's peak anonymous memory (RssAnon,
sampled every 20 ms: what the run itself holds; the per-tick columns are file pages the
kernel writes back and drops) and its VmHWM (resident peak, file pages included), beside
hil.sil.RUN_ANON_MEMORY_MB. Options: --durations-s (default 10,60,600,3600), --trace.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "bench" / "long_run.toml"


def _status_kb(pid: int, key: str) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def child(duration_s: float, out: Path, trace: bool) -> None:
    from hil import sil
    from hil.scenario import MAX_DURATION_ENV, load_scenario

    os.environ[MAX_DURATION_ENV] = str(max(duration_s, 1.0))
    scn = load_scenario(SCENARIO, {"scenario.duration_s": duration_s})
    verdict = sil.run_sil(scn, out, trace=trace).outcome.verdict
    print(verdict, flush=True)


def peak(duration_s: float, trace: bool = False, out: Path | None = None) -> dict[str, Any]:
    """One run in a child: its peak RssAnon and VmHWM (MB), wall time and verdict."""
    d = out or Path(tempfile.mkdtemp(prefix="forcehil-bench-memory-"))
    cmd = [sys.executable, "-m", "bench.run_memory", "--child", str(duration_s), str(d)]
    d.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    with open(d / "stdout.txt", "w+") as fo, open(d / "stderr.txt", "w+") as fe:
        p = subprocess.Popen(cmd + (["--trace"] if trace else []), cwd=ROOT, text=True,
                             stdout=fo, stderr=fe)
        top = [0]
        done = threading.Event()

        def sample() -> None:  # never reaps the child: wait4 below does, for its rusage
            while not done.is_set():
                top[0] = max(top[0], _status_kb(p.pid, "RssAnon"))
                time.sleep(0.02)

        th = threading.Thread(target=sample, daemon=True)
        th.start()
        _, status, ru = os.wait4(p.pid, 0)
        done.set()
        th.join()
        p.returncode = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        out_s, err_s = fo.read(), fe.read()
    if out is None:
        shutil.rmtree(d, ignore_errors=True)
    if p.returncode != 0:
        raise RuntimeError(f"run of {duration_s:g} s failed ({p.returncode}): {err_s[-2000:]}")
    return {"duration_s": duration_s, "trace": trace, "wall_s": time.monotonic() - t0,
            "rss_anon_peak_mb": top[0] / 1024, "vm_hwm_mb": ru.ru_maxrss / 1024,
            "verdict": out_s.strip()}


def report(rows: list[dict[str, Any]]) -> str:
    from hil.sil import RUN_ANON_MEMORY_MB

    lines = [f"SIL run memory (bench/long_run.toml), bound {RUN_ANON_MEMORY_MB} MB anonymous:"]
    for r in rows:
        lines.append(f"  {r['duration_s']:7g} s simulated{' +trace' if r['trace'] else ''}: "
                     f"peak RssAnon {r['rss_anon_peak_mb']:6.0f} MB, VmHWM "
                     f"{r['vm_hwm_mb']:6.0f} MB, wall {r['wall_s']:6.1f} s, {r['verdict']}")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.run_memory")
    ap.add_argument("--durations-s", default="10,60,600,3600")
    ap.add_argument("--trace", action="store_true", help="write trace.mcap too")
    ap.add_argument("--child", nargs=2, metavar=("DURATION_S", "OUT"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        child(float(a.child[0]), Path(a.child[1]), a.trace)
        return 0
    rows = []
    for d in (float(x) for x in a.durations_s.split(",")):
        rows.append(peak(d, a.trace))
        print(report(rows[-1:]).splitlines()[-1], flush=True)
    print(report(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
