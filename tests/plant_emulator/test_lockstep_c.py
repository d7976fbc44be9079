"""The C tick block (plant_emulator.lockstep_c) against the Python tick, over a socketpair
with MockDrive: the same record bit for bit, the same counters, the same plant."""

import copy
import socket
from pathlib import Path

import pytest

from plant_emulator.lockstep import TickRecord, run_lockstep
from plant_emulator.lockstep_c import library_path, load_library
from plant_emulator.physics import Plant, PlantParams
from plant_emulator.timeline import Timeline, TimelineEvent
from tests.plant_emulator.mock_drive import MockDrive
from tests.plant_emulator.test_lockstep import TS, _PairBus

COLUMNS = ("tick", "pos_m", "enc_pos_m", "vel_m_per_s", "current_a", "i_ref_a",
           "force_true_n", "force_cmd_n", "mass_kg", "in_contact", "drive_state")


def _run(use_c: bool, params: dict, events: list[TimelineEvent], n: int = 6000, **kw):
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    MockDrive(b, kt_n=15.0, m_n=1.0, kt_rfob=15.0, m_rfob=0.8, g_dob=1500.0, g_rfob=1000.0,
              cf=1.5, ts=TS, **kw).start()
    plant = Plant(PlantParams(**params), TS)
    rec, blocks = TickRecord(), []
    res = run_lockstep(_PairBus(a), plant, n, Timeline(copy.deepcopy(events), TS), rec, [],  # type: ignore[arg-type]
                       use_c=use_c, on_block=blocks.append, block_ticks=1000,
                       ack_timeout_s=0.5, alive=lambda: None)
    return res, rec, plant, blocks


def test_the_library_is_built():
    assert load_library() is not None, f"{library_path()} missing: cmake --build build/fw"


def _on(at: int = 0) -> list[TimelineEvent]:
    return [TimelineEvent("enable", at_tick=at), TimelineEvent("force", 0.1, at_tick=at)]


CASES = {
    "steps_and_mass_change": ({}, [*_on(), TimelineEvent("force", -0.3, at_tick=3000),
                                   TimelineEvent("mass", 0.7, at_tick=4000),
                                   TimelineEvent("force", 0.2, at_tick=4500)]),
    "contact_made_and_lost_with_a_ramp": ({"contact_pos_m": 2e-5}, [
        *_on(10), TimelineEvent("force", 0.5, at_tick=10),
        TimelineEvent("force_ramp", 0.0, at_tick=3000, duration_ticks=500)]),
    "saturation_and_stroke_end": ({"stroke_max_m": 2e-4, "contact_pos_m": 1.0,
                                   "amp_current_limit_a": 0.05},
                                  [*_on(), TimelineEvent("force", 1.0, at_tick=0)]),
}


@pytest.mark.parametrize("case", CASES)
def test_c_block_gives_the_python_tick_bit_for_bit(case):
    params, events = CASES[case]
    py, rec_py, plant_py, blocks_py = _run(False, params, events)
    c, rec_c, plant_c, blocks_c = _run(True, params, events)
    assert py.error is None and c.error is None
    # the comparison means something only if C stepped the quiet ticks and Python did not
    assert py.c_ticks == 0 and c.c_ticks > 0, (py.c_ticks, c.c_ticks)
    for col in COLUMNS:
        assert getattr(rec_c, col) == getattr(rec_py, col), col
    assert {len(getattr(rec_c, f)) for f in rec_c.__dataclass_fields__} == {6000}
    assert all(isinstance(x, bool) for x in rec_c.in_contact[-10:])
    assert (c.frames_tx, c.frames_rx, c.stale_actuations) == (
        py.frames_tx, py.frames_rx, py.stale_actuations)
    assert (plant_c.mode_switches, plant_c.saturated_ticks, plant_c.stroke_hits) == (
        plant_py.mode_switches, plant_py.saturated_ticks, plant_py.stroke_hits)
    assert blocks_c == blocks_py == [1000, 2000, 3000, 4000, 5000, 6000]
    if case == "contact_made_and_lost_with_a_ramp":
        assert plant_c.mode_switches >= 2  # the hand-back path ran
    if case == "saturation_and_stroke_end":
        assert plant_c.saturated_ticks > 0 and plant_c.stroke_hits > 0


def test_c_block_reports_a_drive_that_stops_answering_with_its_tick():
    res, rec, _, _ = _run(True, {}, _on(), n=1000, drop_after_tick=300)
    assert res.error is not None and res.error.part == "firmware"
    assert res.c_ticks >= 290  # the C block saw the silence, not the Python tick
    assert res.error.tick == 301 and "no ACTUATION for tick 301" in str(res.error)
    assert len(rec) == 301


def test_library_where_the_caller_built_it(monkeypatch: pytest.MonkeyPatch,
                                           tmp_path: Path) -> None:
    """An installed copy builds the library into its cache (hil.firmware.lockstep_library)
    and says where; $FORCEHIL_LOCKSTEP_LIB still wins."""
    from plant_emulator import lockstep_c
    monkeypatch.setattr(lockstep_c, "_CHOSEN", None)
    monkeypatch.delenv(lockstep_c.LIB_ENV, raising=False)
    default = lockstep_c.library_path()
    lockstep_c.use_library(tmp_path / lockstep_c.LIB_NAME)
    assert lockstep_c.library_path() == tmp_path / lockstep_c.LIB_NAME != default
    monkeypatch.setenv(lockstep_c.LIB_ENV, str(tmp_path / "other.so"))
    assert lockstep_c.library_path() == tmp_path / "other.so"
