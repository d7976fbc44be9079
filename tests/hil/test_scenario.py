"""Scenario files: the paper's load, and each broken file gets its own clear message."""

import subprocess
import sys
from pathlib import Path

import pytest

from hil.errors import ScenarioError
from hil.scenario import load_scenario
from hil.suite import find_suites, load_suite

ROOT = Path(__file__).resolve().parents[2]
BROKEN = Path(__file__).parent / "data" / "broken"

# file -> (key named in the message, words of the problem)
EXPECTED = {
    "unknown_key.toml": ("plant.masss_kg", "unknown key"),
    "missing_duration.toml": ("scenario.duration_s", "missing value"),
    "negative_mass.toml": ("plant.mass_kg", "must be a finite number > 0, got -1.0"),
    "unknown_signal.toml": ("specs[0].signal", "unknown signal 'force_tru_n'"),
    "firmware_out_of_range.toml": ("firmware.g_dob_rad_per_s", "out of range"),
    "not_toml.toml": ("", "not valid TOML"),
    "event_after_end.toml": ("events[0].at_s", "not before the end of the run"),
    "event_unknown_kind.toml": ("events[0].kind", "must be one of"),
    "event_missing_value.toml": ("events[0].force_cmd_n", "missing value"),
    "force_beyond_limit.toml": ("events[0].force_cmd_n", "beyond firmware.force_cmd_max_n = 10 N"),
    "spec_window_outside_run.toml": ("specs[0].window_s", "start < end <= duration_s"),
    "duplicate_spec_name.toml": ("specs[1].name", "duplicate spec name 'a'"),
    "cutoff_too_high_for_period.toml": ("firmware.g_dob_rad_per_s", "too high for period_s"),
    "wrong_type.toml": ("scenario.duration_s", "must be a number, got str"),
    "event_bad_condition.toml": ("events[0].when", "must be 'contact' or"),
    "fault_bad_message.toml": ("events[0].message", "must be one of SENSOR, ACTUATION, COMMAND"),
    "fault_rate_above_one.toml": ("events[0].rate", "must lie in (0, 1]"),
    "fault_window_past_end.toml": ("events[0].duration_s", "runs past the end"),
    "spec_fault_code_unknown.toml": ("specs[0].fault_code", "must be a fault code of the DBC"),
}


def test_every_broken_file_is_covered():
    assert sorted(p.name for p in BROKEN.glob("*.toml")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_broken_scenario_message_names_file_key_problem(name):
    key, words = EXPECTED[name]
    with pytest.raises(ScenarioError) as ei:
        load_scenario(BROKEN / name)
    msg = str(ei.value)
    assert name in msg
    assert ei.value.key == key
    assert words in msg


@pytest.mark.parametrize("name", ["negative_mass.toml", "unknown_signal.toml"])
def test_cli_exits_2_before_starting_anything(name, tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(BROKEN / name), "--out",
                        str(out)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert name in r.stderr and EXPECTED[name][0] in r.stderr
    assert not out.exists()  # nothing was started, nothing written


def test_table1_suite_loads_and_ideal_forces():
    (path,) = find_suites(str(ROOT / "scenarios" / "paper" / "table1"))
    suite = load_suite(path)
    ideal = {s.name: s.ideal_force_n() for s in suite.scenarios}
    assert ideal["table1_ktn1.0_mn1.0"] == pytest.approx(0.1)
    assert ideal["table1_ktn0.8_mn1.0"] == pytest.approx(0.125)
    assert ideal["table1_ktn1.2_mn1.0"] == pytest.approx(0.1 / 1.2)
    s = next(s for s in suite.scenarios if s.name == "table1_ktn1.0_mn0.8")
    assert s.firmware["mass_rfob_kg"] == 0.8 and s.plant.env_stiffness_n_per_m == 400.0
    assert s.n_ticks == 20000


def test_overrides_are_checked_too(tmp_path):
    f = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
    assert load_scenario(f, {"plant.mass_kg": 0.5}).plant.mass_kg == 0.5
    with pytest.raises(ScenarioError, match=r"firmware\.mass_rfob_kg"):
        load_scenario(f, {"firmware.mass_rfob_kg": -2.0})


def test_a_named_bitrate_must_carry_the_tick():
    # 10 kHz with telemetry every tick: 4 frames x 135 bits per 100 us = 5.4 Mbit/s
    f = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
    with pytest.raises(ScenarioError, match=r"scenario\.bitrate_bps.*at most 1852 ticks/s"):
        load_scenario(f, {"scenario.bitrate_bps": 1_000_000})
    # 2 frames per tick at 10 kHz (telemetry every 10th, 2.2 frames): 2.97 Mbit/s fits 5M
    ok = load_scenario(f, {"scenario.bitrate_bps": 5_000_000,
                           "firmware.telemetry_decimation": 10})
    assert ok.period_s == 1e-4
    with pytest.raises(ScenarioError, match=r"scenario\.bitrate_bps"):
        load_scenario(f, {"scenario.bitrate_bps": -1})


def test_the_bus_bitrate_check_uses_the_kernels_bitrate():
    from hil.scenario import check_bus_bitrate
    f = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
    plain = load_scenario(f)
    check_bus_bitrate(plain, "can1", 1_000_000, realtime=False)  # lockstep: only slowed
    with pytest.raises(ScenarioError, match=r"firmware\.period_s: 1e\+06 bit/s \(can1's, from "
                       r"its kernel\) does not carry 4 frames.*at most 1852 ticks/s"):
        check_bus_bitrate(plain, "can1", 1_000_000, realtime=True)
    named = load_scenario(f, {"scenario.bitrate_bps": 5_000_000,
                              "firmware.telemetry_decimation": 10})
    assert named.bitrate_bps == 5_000_000
    check_bus_bitrate(named, "can1", 5_000_000, realtime=False)
    with pytest.raises(ScenarioError, match=r"scenario\.bitrate_bps: 1e\+06 bit/s \(can1's, "
                       r"from its kernel, not the 5e\+06 the scenario names\).*3367 ticks/s"):
        check_bus_bitrate(named, "can1", 1_000_000, realtime=False)


def test_event_kinds_and_conditions_parse(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("""
[scenario]
duration_s = 3.0
[[events]]
at_s = 0.0
kind = "force_chirp"
force_cmd_n = 0.1
amplitude_n = 0.05
f0_hz = 1.0
f1_hz = 30.0
duration_s = 2.0
[[events]]
when = "contact"
delay_s = 0.1
kind = "mass_ramp"
mass_kg = 0.8
duration_s = 0.5
""")
    s = load_scenario(f)
    chirp, ramp = s.events
    assert chirp.extra == {"amplitude_n": 0.05, "f0_hz": 1.0, "f1_hz": 30.0, "duration_s": 2.0}
    assert ramp.when == "contact" and ramp.delay_s == 0.1 and ramp.value == 0.8
    assert "when contact + 0.1 s" in ramp.label
    assert s.final_force_cmd_n() == 0.1


def test_unknown_suite_lists_known():
    with pytest.raises(ScenarioError, match=r"known suites: .*paper"):
        find_suites("nonesuch")


def test_scenario_without_plant_table_says_which_defaults(tmp_path):
    f = tmp_path / "no_plant.toml"
    f.write_text("[scenario]\nduration_s = 0.1\n")
    scn = load_scenario(f)
    assert len(scn.notes) == 1
    note = scn.notes[0]
    assert "no [plant] table" in note and "mass_kg = 1" in note and "kt_n_per_a = 15" in note
    out = subprocess.run([sys.executable, "-m", "hil.cli", "validate", str(f)], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0 and "note: no [plant] table" in out.stdout
    with_plant = tmp_path / "plant.toml"
    with_plant.write_text("[scenario]\nduration_s = 0.1\n[plant]\nmass_kg = 2.0\n")
    assert load_scenario(with_plant).notes == []


def test_force_within_raised_limit_is_taken(tmp_path):
    f = tmp_path / "big_force.toml"
    f.write_text("[scenario]\nduration_s = 0.1\n[plant]\nmass_kg = 1.0\n"
                 "[firmware]\nforce_cmd_max_n = 50.0\n"
                 "[[events]]\nat_s = 0.0\nkind = \"force_sine\"\nforce_cmd_n = 20.0\n"
                 "amplitude_n = 25.0\nfrequency_hz = 5.0\nduration_s = 0.05\n")
    assert load_scenario(f).firmware["force_cmd_max_n"] == 50.0
    f.write_text(f.read_text().replace("amplitude_n = 25.0", "amplitude_n = 35.0"))
    with pytest.raises(ScenarioError, match="up to 55 N"):
        load_scenario(f)


def _cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    import os
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], cwd=ROOT, text=True,
                          capture_output=True, env={**os.environ, **(env or {})}, timeout=300)


def test_a_run_too_long_for_memory_is_refused_up_front(tmp_path):
    f = tmp_path / "long.toml"
    f.write_text("[scenario]\nduration_s = 1.0e9\n[plant]\nmass_kg = 1.0\n")
    for args in (("validate", str(f)), ("run", str(f), "--out", str(tmp_path / "o"))):
        out = _cli(*args)
        assert out.returncode == 2, out
        assert "scenario.duration_s: 1e+09 s is longer than the 600 s" in out.stderr
        assert "FORCEHIL_MAX_DURATION_S" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "o" / "trace.mcap").exists()


def test_a_raised_bound_still_refuses_a_trace_the_disk_cannot_hold(tmp_path):
    f = tmp_path / "long.toml"
    f.write_text("[scenario]\nduration_s = 1.0e9\n[plant]\nmass_kg = 1.0\n")
    out = _cli("run", str(f), "--out", str(tmp_path / "o"), "--mode", "sil",
               env={"FORCEHIL_MAX_DURATION_S": "1e12"})
    assert out.returncode == 2 and "the traces would take about" in out.stderr, out
    assert "GB are free at" in out.stderr and "B more while a SIL run lasts" in out.stderr
    bad = _cli("validate", str(f), env={"FORCEHIL_MAX_DURATION_S": "soon"})
    assert bad.returncode == 2 and "FORCEHIL_MAX_DURATION_S: must be a positive" in bad.stderr
