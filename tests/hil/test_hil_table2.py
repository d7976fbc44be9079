"""The Table 2 suite (Figs. 13-15) as real HIL runs over vcan: the phase-lead Q_rfob of
eq. (21) with Mn_rfob = 0.85 Mv against the plain one with Mn_rfob = Mv."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.scenario import load_scenario
from tests.hil.paper_suite import assert_traces_whole_and_in_order, run_suite

ROOT = Path(__file__).resolve().parents[2]
TABLE2 = ROOT / "scenarios" / "paper" / "table2"
pytestmark = pytest.mark.hil
MV = ("0.94", "0.80", "0.70")


@pytest.fixture(scope="module")
def table2(tmp_path_factory: pytest.TempPathFactory, firmware_exe: Path) -> tuple[int, Path, str]:
    return run_suite(tmp_path_factory.mktemp("table2"), "table2", "--no-report")


def _values(out: Path, run: str) -> dict[str, float]:
    suite = json.loads((out / "suite.json").read_text())
    return {m["name"]: m["value"] for m in suite["runs"][run]["measurements"]}


def test_suite_passes_and_reports_where_the_claims_hold(table2):
    code, _, stdout = table2
    assert code == 0, stdout
    assert "suite table2: PASS" in stdout
    for mv in MV:  # informational: printed with their outcome, never failing the suite
        assert f"lead_settles_faster_mv{mv}" in stdout


def test_every_case_settles_on_its_command(table2):
    _, out, _ = table2
    for mv in MV:
        for q in ("plain", "lead"):
            name = f"table2_mv{mv}_{q}"
            scn = load_scenario(TABLE2 / f"mv{mv}_{q}.toml")
            cmd = next(e.value for e in scn.events if e.kind == "force")
            assert json.loads((out / name / "summary.json").read_text())["verdict"] == "PASS"
            assert _values(out, name)["steady_state"] == pytest.approx(cmd, rel=1e-3), name


def test_the_phase_lead_overshoots_less_in_every_case(table2):
    """What the drive shows of eq. (21): with the lead, less overshoot at each Mv; at Mv =
    0.94 it also oscillates less and settles faster, as the paper claims."""
    _, out, _ = table2
    for mv in MV:
        plain, lead = (_values(out, f"table2_mv{mv}_{q}") for q in ("plain", "lead"))
        assert lead["overshoot"] < plain["overshoot"], (mv, plain, lead)
    plain, lead = (_values(out, f"table2_mv0.94_{q}") for q in ("plain", "lead"))
    assert lead["oscillation"] < plain["oscillation"]
    assert lead["settling"] < plain["settling"]


def test_the_traces_are_whole_and_in_order(table2):
    assert_traces_whole_and_in_order(table2[1], 6, "table2_mv0.70_lead")
