"""`python -m bench.live_overhead`: what `hil run --live` with a connected viewer costs a
lockstep HIL run: the same scenario without --live, then with it and a Foxglove WebSocket
client subscribed to every topic; ticks/s from each summary.json. Needs vcan (run it in the
VM: python -m hil.vcan exec --interfaces 4 -- python -m bench.live_overhead)."""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"


def _run(out: Path, live: int | None) -> tuple[float, str]:
    argv = [sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out", str(out),
            "--runs-only"]
    viewer = None
    if live is not None:
        sys.path.insert(0, str(ROOT))
        from tests.hil.foxglove_client import Viewer
        argv += ["--live", str(live)]
        viewer = Viewer(f"ws://127.0.0.1:{live}", connect_timeout_s=300)
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=ROOT)
    if viewer is not None:
        viewer.start()
    text, _ = proc.communicate()
    got = 0
    if viewer is not None:
        viewer.stop()
        got = sum(len(v) for v in viewer.received.values())
    if proc.returncode != 0:
        raise SystemExit(f"run failed ({proc.returncode}):\n{text}")
    m = json.loads((out / "summary.json").read_text())["metrics"]
    live_line = next((ln for ln in text.splitlines() if ln.startswith("live: ") and
                      "served" in ln), "")
    return float(m["ticks_per_s"]), (f"{live_line}; the viewer received {got:,}"
                                     if viewer is not None else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="pairs of runs (default 1)")
    args = ap.parse_args()
    if os.environ.get("FORCEHIL_IN_VM") != "1" and not Path("/sys/class/net/vcan0").exists():
        raise SystemExit("needs vcan0: python -m hil.vcan exec --interfaces 4 -- "
                         "python -m bench.live_overhead")
    with tempfile.TemporaryDirectory() as d:
        for i in range(args.repeat):
            with socket.socket() as s:
                s.bind(("127.0.0.1", 0))
                port = s.getsockname()[1]
            base, _ = _run(Path(d) / f"plain{i}", None)
            live, note = _run(Path(d) / f"live{i}", port)
            print(f"lockstep {SCENARIO.stem}: {base:,.0f} ticks/s without --live, "
                  f"{live:,.0f} ticks/s with --live and a viewer subscribed to every topic "
                  f"({100 * (live / base - 1):+.1f} %)", flush=True)
            print(f"  {note}", flush=True)


if __name__ == "__main__":
    main()
