"""The eq. (13) suite as real HIL runs over vcan: the Mn_rfob stability boundary found by
probing the C firmware, against the exact boundary of the sampled-data model's poles and
the paper's continuous-time condition."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.hil


def test_the_boundary_the_drive_shows_is_the_sampled_models(tmp_path: Path,
                                                             firmware_exe: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "hil.cli", "suite", "paper/eq13", "--out",
                        str(tmp_path), "--no-report"], capture_output=True, text=True,
                       cwd=ROOT, timeout=1800)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "suite eq13: PASS" in r.stdout
    s = json.loads((tmp_path / "eq13" / "suite.json").read_text())["searches"][0]
    lo, hi = s["bracket"]
    stable = {p["value"]: p["unstable"] for p in s["probes"] if p["growth_per_s"] is not None}
    # the bracket is measured: a stable probe below, a growing one above, close together
    assert stable[lo] is False and stable[hi] is True and hi - lo < 0.01
    pred = s["predicted"]
    # where the drive's oscillation stops decaying is the sampled-data model's boundary,
    # within the suite's tolerance, and below the paper's continuous eq. (13) by about 3 %
    assert abs(s["estimate"] / pred["exact_sampled"] - 1) * 100 <= s["tolerance_pct"]
    assert -3.5 < (s["estimate"] / pred["eq13_limit"] - 1) * 100 < -2.0
    assert f"HIL {s['estimate']:.4f}" in r.stdout
