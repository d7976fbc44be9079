"""A paper suite run for the HIL tests as a user runs it (`hil suite`), and the checks its
traces share."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from hil.trace.verify import verify

ROOT = Path(__file__).resolve().parents[2]


def run_suite(out: Path, name: str, *args: str, timeout_s: float = 1800.0
              ) -> tuple[int, Path, str]:
    """`hil suite paper/NAME --out OUT ARGS`: (exit code, the suite's folder, stdout)."""
    r = subprocess.run([sys.executable, "-m", "hil.cli", "suite", f"paper/{name}", "--out",
                        str(out), *args], capture_output=True, text=True, cwd=ROOT,
                       timeout=timeout_s)
    print(r.stdout, r.stderr)
    return r.returncode, out / name, r.stdout


def assert_traces_whole_and_in_order(suite_dir: Path, n_runs: int, verified: str) -> None:
    """Every run left a trace, and run ``verified``'s passes `hil trace verify`: whole, and
    log times that never go down across the file (one trace: in the VM, verify reads a
    Fig. 8 trace in about a minute)."""
    traces = sorted(suite_dir.glob("*/trace.mcap"))
    assert len(traces) == n_runs
    rep = verify(suite_dir / verified / "trace.mcap")
    assert rep.ok, (verified, rep.problems)
