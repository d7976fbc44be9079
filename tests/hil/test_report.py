"""hil.report on a made-up suite folder: junit.xml counts and report.html with its figures.

The traces are written by RunRecorder fed synthetic frames and ticks, as a run feeds it,
so no CAN is needed.
"""

from __future__ import annotations

import io
import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path

import pytest

from hil.recorder import RunRecorder
from hil.report import write_suite_report
from hil.report.progress import Progress
from hil.scenario import load_scenario
from plant_emulator.lockstep import RX, Frame, TickRecord
from protocols import frame_id
from protocols.codec import MessageCodec

PERIOD = 1e-3
STEP_TOML = """\
[scenario]
name = "{name}"
duration_s = 0.3

[plant]
kt_n_per_a = 15.0
mass_kg = 1.0

[firmware]
period_s = 1.0e-3
kt_rfob_n_per_a = {kt_rfob}
mass_rfob_kg = {mass_rfob}
g_dob_rad_per_s = 500.0
g_rfob_rad_per_s = 300.0
{fw_extra}

[[events]]
at_s = 0.0
kind = "enable"

[[events]]
at_s = 0.0
kind = "{force_kind}"
force_cmd_n = 0.1
{extra}
"""
CHIRP_EXTRA = "amplitude_n = 0.05\nf0_hz = 1.0\nf1_hz = 100.0\nduration_s = 0.3\n"


def _write_run(folder: Path, name: str, *, kt_rfob: float = 15.0, mass_rfob: float = 1.0,
               chirp: bool = False, tau_s: float = 0.02, fw_extra: str = "",
               margins: dict[str, float] | None = None) -> dict[str, object]:
    """A run folder (trace.mcap, summary.json, prediction.json); returns its suite.json entry."""
    folder.mkdir(parents=True)
    src = folder / f"{name}.toml"
    src.write_text(STEP_TOML.format(name=name, kt_rfob=kt_rfob, mass_rfob=mass_rfob,
                                    force_kind="force_chirp" if chirp else "force",
                                    extra=CHIRP_EXTRA if chirp else "", fw_extra=fw_extra))
    scn = load_scenario(src)
    node = scn.node_id
    tel = MessageCodec("TELEMETRY_FORCE")
    rec = RunRecorder(folder / "trace.mcap", bus="vcan9", node_id=node, period_s=PERIOD,
                      metadata={"scenario": name, "scenario_file": str(src),
                                "node_id": str(node), "period_s": repr(PERIOD)},
                      attachments={src.name: scn.source})
    for e in scn.events:
        rec.event(e.at_s or 0.0, e.kind, e.label)
    gain = 15.0 / kt_rfob
    cmd: Callable[[float], float]
    if chirp:  # a linear chirp, and a first-order lag of it (made-up but measurable)
        def cmd(t: float) -> float:
            return 0.1 + 0.05 * math.sin(2 * math.pi * (1.0 * t + 0.5 * 330.0 * t * t))
    else:
        def cmd(t: float) -> float:
            return 0.1
    r = TickRecord()
    frames = []
    y = 0.0
    for k in range(scn.n_ticks):
        t = k * PERIOD
        y += (gain * cmd(t) - y) * PERIOD / tau_s
        for col, v in (("pos_m", y / 400), ("enc_pos_m", y / 400), ("vel_m_per_s", 0.0),
                       ("current_a", 0.0), ("i_ref_a", 0.0), ("force_true_n", y),
                       ("force_cmd_n", cmd(t)), ("mass_kg", 1.0)):
            getattr(r, col).append(v)
        r.tick.append(k)
        r.in_contact.append(True)
        r.latency_ns.append(0)
        frames.append(Frame(k, k, frame_id("TELEMETRY_FORCE", node),
                            tel.encode({"tick_lo": k & 0xFFFF, "force_hat_n": y * 0.98,
                                        "dist_hat_n": y}), RX))
    rec.write_block(frames, r)
    rec.finish()
    t_pred = [k * PERIOD for k in range(scn.n_ticks)]
    (folder / "prediction.json").write_text(json.dumps({
        "digest": "x", "steady_state_n": gain * 0.1, "settling_time_s": 0.08,
        "overshoot_pct": 0.0, "full": {"sampled": {"margins": {
            k: {"phase_margin_deg": v} for k, v in (margins or {}).items()}}},
        "step": {"t_s": t_pred, "force_n": [
            gain * 0.1 * (1 - math.exp(-t / 0.021)) for t in t_pred]}}))
    meas = [{"name": "settling", "kind": "settling_time", "signal": "force_true_n",
             "value": 0.078, "unit": "s", "limit": "0.0776 <= x <= 0.0824", "outcome": "FAIL",
             "detail": "", "predicted": 0.08},
            {"name": "steady_state", "kind": "steady_state", "signal": "force_true_n",
             "value": gain * 0.1, "unit": "N", "limit": "x", "outcome": "PASS", "detail": "",
             "predicted": None},
            {"name": "resonance", "kind": "resonance_frequency", "signal": "force_true_n",
             "value": None, "unit": "Hz", "limit": "", "outcome": "UNSET",
             "detail": "no peak", "predicted": None}]
    summary = {"scenario": name, "verdict": "FAIL", "error": None, "measurements": meas,
               "parameters": {"plant": {"kt_n_per_a": 15.0, "mass_kg": 1.0},
                              "firmware": dict(scn.firmware)},
               "metrics": {"wall_s": 1.5}}
    (folder / "summary.json").write_text(json.dumps(summary))
    return {"verdict": "FAIL", "error": None, "out_dir": str(folder), "measurements": meas}


@pytest.fixture(scope="module")
def suite_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("suite") / "table1"
    runs = {}
    for ktn in (0.8, 1.0):
        for mn in (0.8, 1.2):
            n = f"table1_ktn{ktn}_mn{mn}"
            runs[n] = _write_run(d / n, n, kt_rfob=15.0 * ktn, mass_rfob=mn,
                                 tau_s=0.02 / mn)
    runs["chirp_mn1.0"] = _write_run(d / "chirp_mn1.0", "chirp_mn1.0", chirp=True)
    runs["broken"] = {"verdict": "ERROR", "error": "firmware at t = 0.1 s: exited with 139",
                      "out_dir": str(d / "broken"), "measurements": []}
    checks = [
        {"name": "settling_shortens", "kind": "decreasing", "spec": "settling", "values": [],
         "outcome": "FAIL", "detail": "0.08 > 0.09"},
        {"name": "claim_ktn", "kind": "increasing", "spec": "settling", "values": [],
         "outcome": "DOES NOT HOLD", "detail": "0.1 < 0.09", "informational": True},
        {"name": "unset_check", "kind": "decreasing", "spec": "settling", "values": [],
         "outcome": "UNSET", "detail": "a value is missing"},
    ]
    search = {"name": "eq13", "parameter": "firmware.mass_rfob_kg", "estimate": 1.7,
              "probes": [{"value": 1.0, "growth_per_s": -20.0}, {"value": 1.4,
                                                                "growth_per_s": -5.0},
                         {"value": 1.8, "growth_per_s": 3.0}],
              "predicted": {"eq13_limit": 1.6, "exact_sampled": 1.72}}
    (d / "suite.json").write_text(json.dumps({"suite": "table1", "verdict": "ERROR",
                                              "runs": runs, "checks": checks,
                                              "search": search}))
    return d


@pytest.fixture(scope="module")
def report(suite_dir: Path) -> dict[str, Path]:
    return write_suite_report(suite_dir)


def test_junit_counts_failures_and_errors(report: dict[str, Path]) -> None:
    root = ET.parse(report["junit"]).getroot()
    ts = root.find("testsuite")
    assert ts is not None and ts.get("name") == "table1"
    cases = ts.findall("testcase")
    # 5 runs x 3 specs + 1 rig error + 3 checks
    assert len(cases) == int(ts.get("tests", -1)) == 19
    # FAIL settling and UNSET resonance per run, FAIL and UNSET checks; the claim passes
    assert int(ts.get("failures", -1)) == 5 * 2 + 2
    assert int(ts.get("errors", -1)) == 1
    assert root.get("tests") == ts.get("tests")
    rig = next(c for c in cases if c.get("name") == "(rig)")
    err = rig.find("error")
    assert err is not None and "exited with 139" in err.get("message", "")
    unset = next(c for c in cases if c.get("name") == "resonance")
    f = unset.find("failure")
    assert f is not None and f.get("type") == "UNSET" and "no peak" in f.get("message", "")
    claim = next(c for c in cases if c.get("name") == "claim_ktn")
    assert claim.find("failure") is None
    assert "DOES NOT HOLD" in (claim.findtext("system-out") or "")
    assert {c.get("classname") for c in cases} >= {"table1.table1_ktn0.8_mn0.8",
                                                  "table1.checks"}


def test_html_references_the_figures_beside_it(report: dict[str, Path],
                                               suite_dir: Path) -> None:
    page = report["html"].read_text()
    srcs = re.findall(r'<img src="([^"]+)"', page)
    assert set(srcs) == {"report-step-ktn0.8.png", "report-step-ktn1.png", "report-chirp.png",
                         "report-search.png"}
    for s in srcs:
        png = suite_dir / s
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "paper Fig. 5" in page and "paper Fig. 8" in page
    assert "DOES NOT HOLD" in page and "ERROR" in page and "no peak" in page
    # measured against predicted: settling 0.078 against 0.08 -> -2.5 %
    assert "-2.50 %" in page


def test_report_subcommand(suite_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hil.cli import main

    assert main(["report", str(suite_dir)]) == 0
    assert "junit.xml" in capsys.readouterr().out


def test_progress_plain_lines_when_not_a_tty() -> None:
    buf = io.StringIO()
    p = Progress(3, "table1", stream=buf)
    p.update(1, "ktn0.8_mn0.8 PASS")
    p.update(3, "done")
    p.close()
    assert buf.getvalue().splitlines() == ["table1 [1/3] ktn0.8_mn0.8 PASS",
                                           "table1 [3/3] done"]


def test_progress_bar_redraws_in_place_on_a_tty() -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    buf = Tty()
    with Progress(4, "suite", stream=buf) as p:
        p.update(2, "half")
    out = buf.getvalue()
    assert out.startswith("\r") and out.endswith("\n") and "#" in out and "2/4" in out


def test_table2_suite_gets_figures_per_virtual_mass_and_the_margin_table(
        tmp_path: Path) -> None:
    d = tmp_path / "table2"
    runs = {}
    for mv in (0.94, 0.8):
        for lead in (1, 0):
            n = f"table2_mv{mv}_{'comp' if lead else 'plain'}"
            runs[n] = _write_run(d / n, n, mass_rfob=round(mv * (0.85 if lead else 1), 3),
                                 fw_extra=f"mass_dob_kg = {mv}\nlead_enabled = {lead}",
                                 margins={"L1": 61.5 if lead else 12.25, "L2": 80.0})
    (d / "suite.json").write_text(json.dumps({"suite": "table2", "verdict": "FAIL",
                                              "runs": runs, "checks": []}))
    out = write_suite_report(d)
    assert {"table2-mv0.94", "table2-mv0.8"} <= set(out)
    page = out["html"].read_text()
    assert "Table 2: phase-lead compensation" in page
    assert "61.5 deg" in page and "12.25 deg" in page
    assert "report-table2-mv0.94.png" in page


def test_progress_details_of_a_run_come_every_few_seconds_in_a_log(monkeypatch) -> None:
    from hil.report import progress as progress_mod

    clock = [100.0]
    monkeypatch.setattr(progress_mod.time, "monotonic", lambda: clock[0])
    buf = io.StringIO()
    p = Progress(2, "table1", stream=buf)
    for k in range(1, 200):  # a run's blocks of ticks, 0.125 s apart
        clock[0] += 0.125
        p.detail(f"run: tick {k * 1000}")
    lines = buf.getvalue().splitlines()
    # 24.9 s of ticks: a line every 5 s, not one per block
    assert lines == [f"table1 [0/2] run: tick {k}" for k in (40000, 80000, 120000, 160000)]


def test_the_verdict_table_prints_the_bus_load_per_tick() -> None:
    from hil.outcome import RunOutcome
    from hil.report.tables import verdict_table

    # a HIL run's summary as the recorder writes it: 40,300 frames over 10,000 ticks of 100 us
    hil = {"bus": {"frames_recorded": 40300}, "metrics": {"ticks": 10000},
           "parameters": {"firmware": {"period_s": 1e-4}}}
    text = verdict_table([RunOutcome("t1", Path("."), "PASS", summary=hil),
                          RunOutcome("sil", Path("."), "PASS", summary={"metrics": {"ticks": 9}})])
    # 4.03 frames x 135 bits (a classic frame at worst-case stuffing) = 544 bits a tick
    assert "bus load t1: 4.03 frames a tick, at most 544 bits: 5.44 Mbit/s at 100 us a tick" \
        in text.splitlines()
    assert "bus load sil" not in text  # no bus in SIL
