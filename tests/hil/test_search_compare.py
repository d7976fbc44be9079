"""The eq. (13) search and `hil compare`, run for real in SIL (the C core, no bus): what
they judge, and that they can fail."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hil.search import predicted_boundary, run_search
from hil.sil import run_sil
from hil.suite import load_suite

ROOT = Path(__file__).resolve().parents[2]
SUITE = ROOT / "scenarios" / "paper" / "eq13" / "suite.toml"


def _sil(scn, out):  # type: ignore[no-untyped-def]
    return run_sil(scn, out, trace=False).outcome


@pytest.fixture(scope="module")
def search_def():  # type: ignore[no-untyped-def]
    (sd,) = load_suite(SUITE).searches
    return sd


def test_search_finds_the_sampled_boundary_in_sil(search_def, tmp_path):  # type: ignore[no-untyped-def]
    pred = predicted_boundary(search_def)
    res = run_search(search_def, tmp_path, _sil, pred)
    assert res.outcome == "PASS", res.detail
    assert abs(res.estimate - pred["exact_sampled"]) / pred["exact_sampled"] < 0.0025
    # the probes bracket it: a stable one below the estimate, an unstable one above
    assert any(not p.unstable and p.value < res.estimate for p in res.probes)
    assert any(p.unstable and p.value >= res.estimate for p in res.probes)


def test_search_fails_against_a_boundary_it_does_not_find(search_def, tmp_path):  # type: ignore[no-untyped-def]
    wrong = {"exact_sampled": 1.70}  # 5 % above what the loop does
    res = run_search(search_def, tmp_path, _sil, wrong)
    assert res.outcome == "FAIL" and res.gap_pct < -2


def test_search_without_a_model_boundary_judges_nothing(search_def, tmp_path):  # type: ignore[no-untyped-def]
    res = run_search(search_def, tmp_path, _sil, {})
    assert res.outcome == "UNSET" and "no model boundary" in res.detail


def _compare(tmp_path: Path, *sets: str) -> tuple[int, str, dict]:  # type: ignore[type-arg]
    cmd = [sys.executable, "-m", "hil.cli", "compare", str(ROOT / "scenarios" / "paper" /
                                                           "table1" / "base.toml"),
           "--out", str(tmp_path), "--no-hil", *[x for s in sets for x in ("--set", s)]]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    data = json.loads((tmp_path / "compare.json").read_text()) if r.returncode in (0, 1) \
        else {}
    return r.returncode, r.stdout + r.stderr, data


def test_compare_model_and_sil_agree_on_table1(tmp_path):  # type: ignore[no-untyped-def]
    code, out, data = _compare(tmp_path)
    assert code == 0, out
    assert data["agree"] is True and set(data["rows"]) == {"model", "sil"}
    ref = data["reference_n"]
    assert abs(data["rows"]["sil"]["steady_state_n"] - ref) / ref < 0.01
    assert "compare: AGREE" in out


def test_the_brackets_ends_run_two_at_once_to_the_same_result(search_def, tmp_path):  # type: ignore[no-untyped-def]
    """A suite with two buses runs the bracket's ends side by side (run_two): the same
    probes, in the same order and folders, as one after another."""
    pred = predicted_boundary(search_def)
    seen: list[list[str]] = []

    def two(jobs):  # type: ignore[no-untyped-def]
        seen.append([d.name for _, d in jobs])
        return [_sil(s, d) for s, d in jobs]

    one = run_search(search_def, tmp_path / "one", _sil, pred)
    both = run_search(search_def, tmp_path / "two", _sil, pred, run_two=two)
    assert seen == [[f"probe_00_{search_def.lo:.6g}", f"probe_01_{search_def.hi:.6g}"]]
    assert [(p.value, p.growth_per_s) for p in both.probes] == \
        [(p.value, p.growth_per_s) for p in one.probes]
    assert both.estimate == one.estimate
