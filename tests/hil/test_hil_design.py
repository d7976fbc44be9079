"""hil design's worst cases as lockstep HIL runs over vcan (the firmware process and the
plant): the design's and the paper rule's slowest point of the Table 2 range, each run's
settling, overshoot and envelope against the sampled-data prediction (the paper suites'
3 % and 2 %), and the design settling sooner than the paper's rule, as predicted."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
WORST = ROOT / "scenarios" / "design" / "table2_worst"
pytestmark = pytest.mark.hil


def _run(name: str, out: Path) -> dict:
    r = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(WORST / f"{name}.toml"),
                        "--out", str(out)], capture_output=True, text=True, cwd=ROOT,
                       timeout=900)
    print(r.stdout, r.stderr)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads((out / "summary.json").read_text())


def test_worst_cases_on_the_drive_as_predicted(tmp_path: Path, firmware_exe: Path) -> None:
    got = {}
    for name in ("design_worst_settling", "paper_worst_settling"):
        s = _run(name, tmp_path / name)
        m = {x["name"]: x for x in s["measurements"]}
        assert s["verdict"] == "PASS"
        for spec in ("settling", "overshoot", "envelope", "steady_state"):
            assert m[spec]["outcome"] == "PASS", (name, m[spec])
        got[name] = m["settling"]["value"]
    assert got["design_worst_settling"] < got["paper_worst_settling"]
