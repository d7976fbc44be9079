"""The Fig. 8 suite as real HIL runs over vcan: the resonance of F_res/F_cmd per mass case,
measured by the drive's response to a sweep, against the sampled-data model's Bode."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest

from tests.hil.paper_suite import assert_traces_whole_and_in_order, run_suite

pytestmark = pytest.mark.hil
MASSES = ("0.6", "0.8", "1.0", "1.2", "1.4")


@pytest.fixture(scope="module")
def fig8(tmp_path_factory: pytest.TempPathFactory, firmware_exe: Path) -> tuple[int, Path, str]:
    return run_suite(tmp_path_factory.mktemp("fig8"), "fig8", "--no-report", timeout_s=2400)


def test_suite_passes_and_the_resonance_falls_as_the_mass_grows(fig8):
    code, out, stdout = fig8
    assert code == 0, stdout
    assert "suite fig8: PASS" in stdout
    suite = json.loads((out / "suite.json").read_text())
    check = next(c for c in suite["checks"] if c["name"] == "resonance_falls_as_mass_grows")
    assert check["outcome"] == "PASS"
    f = [next(m["value"] for m in suite["runs"][f"fig8_m{m}"]["measurements"]
              if m["name"] == "resonance") for m in MASSES]
    assert all(a > b for a, b in itertools.pairwise(f)), f


def test_each_resonance_is_the_models_within_its_spec(fig8):
    _, out, _ = fig8
    for m in MASSES:
        s = json.loads((out / f"fig8_m{m}" / "summary.json").read_text())
        res = next(x for x in s["measurements"] if x["name"] == "resonance")
        assert res["outcome"] == "PASS", (m, res)
        assert s["verdict"] == "PASS", m


def test_the_traces_are_whole_and_in_order(fig8):
    assert_traces_whole_and_in_order(fig8[1], 5, "fig8_m1.0")
