"""The lockstep loop against MockDrive over a socketpair (no CAN needed)."""

import socket
from typing import Any

import pytest

from plant_emulator.lockstep import TickRecord, run_lockstep
from plant_emulator.physics import Plant, PlantParams
from plant_emulator.timeline import Timeline, TimelineEvent
from protocols import frame_id
from tests.plant_emulator.mock_drive import MockDrive

TS = 1e-4


class _PairBus:
    """Just enough of lockstep.Bus for run_lockstep, on one end of a socketpair."""

    def __init__(self, sock: Any, channel: str = "pair") -> None:
        self.sock = sock
        self.channel = channel  # what a BusStateError or BusGoneError names
        self.node_id = 1
        self.ids = {m: frame_id(m, 1) for m in ("SENSOR", "ACTUATION", "COMMAND")}
        from protocols.codec import MessageCodec
        self._cmd = MessageCodec("COMMAND")

    def send_command(self, mode: int, force_cmd_n: float, clear_fault: bool = False) -> bytes:
        from plant_emulator.lockstep import CAN_FRAME
        data = self._cmd.encode({"mode": mode, "clear_fault": int(clear_fault), "seq": 1,
                                 "force_cmd_n": force_cmd_n})
        self.sock.send(CAN_FRAME.pack(self.ids["COMMAND"], 8, data))
        return data


def _rig(ratio_kt: float, ratio_m: float, **kw):
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    drive = MockDrive(b, kt_n=15.0, m_n=1.0, kt_rfob=15.0 * ratio_kt, m_rfob=ratio_m,
                      g_dob=1500.0, g_rfob=1000.0, cf=1.5, ts=TS, **kw)
    drive.start()
    return _PairBus(a), drive


@pytest.mark.parametrize("ratio_kt", [0.8, 1.0, 1.2])
def test_table1_steady_state_with_mock_drive(ratio_kt):
    bus, _ = _rig(ratio_kt, 1.0)
    plant = Plant(PlantParams(), TS)
    rec, frames = TickRecord(), []
    ev = Timeline([TimelineEvent("enable", at_tick=0), TimelineEvent("force", 0.1, at_tick=0)],
                  TS)
    res = run_lockstep(bus, plant, 20000, ev, rec, frames)  # type: ignore[arg-type]
    assert res.error is None
    assert res.ticks_done == 20000
    tail = rec.force_true_n[15000:]
    mean = sum(tail) / len(tail)
    assert mean == pytest.approx(0.1 / ratio_kt, rel=0.005)
    # one SENSOR and one ACTUATION per tick, plus the two COMMAND frames
    assert res.frames_tx == 20002 and res.frames_rx == 20000
    assert frames == []  # the clean path leaves the frames to the recorder's listener


def test_drive_that_stops_answering_is_reported_with_its_tick():
    bus, _ = _rig(1.0, 1.0, drop_after_tick=100)
    plant = Plant(PlantParams(), TS)
    rec: TickRecord = TickRecord()
    res = run_lockstep(bus, plant, 1000, Timeline([TimelineEvent("enable", at_tick=0)], TS),
                       rec, [],  # type: ignore[arg-type]
                       ack_timeout_s=0.2, alive=lambda: None)
    assert res.error is not None
    assert res.error.part == "firmware" and res.error.tick == 101
    assert "no ACTUATION for tick 101" in str(res.error)
    assert len(rec) == 101  # the data up to then is kept


def test_block_callback_runs_every_block():
    bus, _ = _rig(1.0, 1.0)
    seen = []
    res = run_lockstep(bus, Plant(PlantParams(), TS), 500, Timeline([], TS), TickRecord(), [],  # type: ignore[arg-type]
                       on_block=seen.append, block_ticks=200)
    assert res.error is None and seen == [200, 400]


def test_the_loop_sends_from_one_cpu_and_gives_the_others_back() -> None:
    """vcan orders one sender's frames only within a CPU (plant_emulator.lockstep
    sends_on_one_cpu): the loop's thread stays on one CPU while it runs."""
    import os

    from plant_emulator.lockstep import sends_on_one_cpu

    before = os.sched_getaffinity(0)
    with sends_on_one_cpu() as cpu:
        assert cpu is not None and os.sched_getaffinity(0) == {cpu}
        assert cpu in before
    assert os.sched_getaffinity(0) == before


def test_a_parallel_worker_names_the_cpu_its_loop_takes(monkeypatch) -> None:
    """A suite's workers set FORCEHIL_LOOP_CPU to their index: worker i's loop takes the
    i-th allowed CPU (modulo their count), not whichever CPU it happened to be on."""
    import os

    from plant_emulator.lockstep import LOOP_CPU_ENV, sends_on_one_cpu

    allowed = sorted(os.sched_getaffinity(0))
    for index in range(len(allowed) + 1):
        monkeypatch.setenv(LOOP_CPU_ENV, str(index))
        with sends_on_one_cpu() as cpu:
            assert cpu == allowed[index % len(allowed)]
            assert os.sched_getaffinity(0) == {cpu}
    assert sorted(os.sched_getaffinity(0)) == allowed
