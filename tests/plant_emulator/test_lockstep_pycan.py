"""The lockstep loop through python-can's Bus (PyCanSocket, the path of every interface but
SocketCAN), on python-can's own virtual interface, against MockDrive (a unit test's stand-in
for the firmware) bridged onto it: the same ticks as over a raw socket, and a bus that
reports bus-off or goes away ends the loop with an error naming the bus."""

from __future__ import annotations

import socket
import threading
import uuid

import can
import pytest

from plant_emulator.lockstep import (
    CAN_FRAME,
    BusGoneError,
    BusStateError,
    PyCanSocket,
    TickRecord,
    message_id,
    run_lockstep,
)
from plant_emulator.physics import Plant, PlantParams
from plant_emulator.timeline import Timeline, TimelineEvent
from protocols import frame_id
from protocols.errframes import EFF_MASK, ERR_FLAG
from tests.plant_emulator.mock_drive import MockDrive
from tests.plant_emulator.test_lockstep import _PairBus

TS = 1e-4
SENSOR = frame_id("SENSOR", 1)


def _drive(sock: socket.socket) -> MockDrive:
    d = MockDrive(sock, kt_n=15.0, m_n=1.0, kt_rfob=15.0, m_rfob=1.0, g_dob=1500.0,
                  g_rfob=1000.0, cf=1.5, ts=TS)
    d.start()
    return d


class _Bridge:
    """MockDrive's socket onto a python-can virtual channel (the drive's adapter);
    ``on_sensor(tick)`` may answer a SENSOR with frames of its own (python-can Messages)."""

    def __init__(self, channel: str, on_sensor=None) -> None:
        a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.drive = _drive(b)
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.a = a
        self.on_sensor = on_sensor
        self.stop = False
        self.threads = [threading.Thread(target=self._to_bus, daemon=True),
                        threading.Thread(target=self._to_drive, daemon=True)]
        for t in self.threads:
            t.start()

    def _to_bus(self) -> None:
        self.a.settimeout(0.1)
        while not self.stop:
            try:
                cid, dlc, d = CAN_FRAME.unpack(self.a.recv(16))
            except (TimeoutError, OSError):
                continue
            self.bus.send(can.Message(arbitration_id=cid & EFF_MASK, is_extended_id=False,
                                      data=d[:dlc]))

    def _to_drive(self) -> None:
        while not self.stop:
            m = self.bus.recv(0.1)
            if m is None:
                continue
            if m.arbitration_id == SENSOR and self.on_sensor is not None:
                for extra in self.on_sensor(int.from_bytes(m.data, "little") & 0xFFFF):
                    self.bus.send(extra)
            self.a.send(CAN_FRAME.pack(message_id(m), m.dlc, bytes(m.data).ljust(8, b"\0")))

    def close(self) -> None:
        # the threads end first (each sees stop within its 0.1 s timeout), then the bus: a
        # send in flight on a bus shut down under it raises "Cannot operate on a closed bus"
        self.stop = True
        for t in self.threads:
            t.join(5.0)
        self.bus.shutdown()


def _timeline() -> Timeline:
    return Timeline([TimelineEvent("enable", at_tick=0), TimelineEvent("force", 0.1,
                                                                       at_tick=0)], TS)


def _run_pycan(n: int, on_sensor=None, **kw):
    ch = f"pycan-{uuid.uuid4().hex}"
    bridge = _Bridge(ch, on_sensor)
    plant_bus = can.Bus(interface="virtual", channel=ch)
    node = _PairBus(PyCanSocket(plant_bus), ch)
    rec = TickRecord()
    try:
        res = run_lockstep(node, Plant(PlantParams(), TS), n, _timeline(), rec, [],  # type: ignore[arg-type]
                           **kw)
    finally:
        bridge.close()
        plant_bus.shutdown()
    return res, rec


def test_python_can_path_runs_the_same_ticks_as_the_raw_socket():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    _drive(b)
    raw = TickRecord()
    r0 = run_lockstep(_PairBus(a, "pair"), Plant(PlantParams(), TS), 3000, _timeline(), raw, [])  # type: ignore[arg-type]
    r1, rec = _run_pycan(3000)
    assert r0.error is None and r1.error is None
    assert r1.c_ticks == 0 and r1.ticks_done == 3000
    assert rec.force_true_n == raw.force_true_n and rec.i_ref_a == raw.i_ref_a
    assert r1.frames_tx == r0.frames_tx


def test_pycan_socket_keeps_the_identifier_flags_and_times_out():
    ch = f"pycan-{uuid.uuid4().hex}"
    with can.Bus(interface="virtual", channel=ch) as x, \
            can.Bus(interface="virtual", channel=ch) as y:
        s = PyCanSocket(x)
        s.send(CAN_FRAME.pack(0x80000000 | 0x1ABCDE, 2, b"\1\2".ljust(8, b"\0")))
        m = y.recv(1.0)
        assert m is not None and m.is_extended_id and m.arbitration_id == 0x1ABCDE
        y.send(can.Message(arbitration_id=0x40, is_error_frame=True, data=bytes(8)))
        cid, dlc, _ = CAN_FRAME.unpack(s.recv(16))
        assert cid == ERR_FLAG | 0x40 and dlc == 8
        s.settimeout(0.01)
        with pytest.raises(TimeoutError):
            s.recv(16)
        s.setblocking(False)
        with pytest.raises(BlockingIOError):
            s.recv(16)


@pytest.mark.parametrize(("data1", "cls", "said"), [(0, 0x040, "bus-off"),
                                                    (0x20, 0x004, "TX error passive")])
def test_bus_off_or_error_passive_ends_the_loop_naming_the_bus(data1, cls, said):
    def on_sensor(tick: int) -> list[can.Message]:
        if tick != 300:
            return []
        return [can.Message(arbitration_id=0x004, is_error_frame=True,
                            data=bytes((0, 0x08, 0, 0, 0, 0, 0, 0))),  # a warning: goes on
                can.Message(arbitration_id=cls, is_error_frame=True,
                            data=bytes((0, data1, 0, 0, 0, 0, 0, 0)))]
    res, rec = _run_pycan(1000, on_sensor)
    assert isinstance(res.error, BusStateError)
    assert res.error.part == "bus" and res.error.tick == 300
    assert "CAN bus pycan-" in str(res.error) and said in str(res.error)
    assert len(rec) == 300  # the ticks up to then are kept


def test_an_adapter_that_goes_away_ends_the_loop_naming_the_bus():
    closing: list[can.BusABC] = []

    def on_sensor(tick: int) -> list[can.Message]:
        if tick == 200:
            closing[0].shutdown()  # python-can's closed bus: CanOperationError, as unplugged
        return []
    ch = f"pycan-{uuid.uuid4().hex}"
    bridge = _Bridge(ch, on_sensor)
    plant_bus = can.Bus(interface="virtual", channel=ch)
    closing.append(plant_bus)
    rec = TickRecord()
    try:
        res = run_lockstep(_PairBus(PyCanSocket(plant_bus), ch), Plant(PlantParams(), TS), 1000,  # type: ignore[arg-type]
                           _timeline(), rec, [], ack_timeout_s=2.0)
    finally:
        bridge.close()
    assert isinstance(res.error, BusGoneError)
    assert f"CAN bus {ch} went away during the run" in str(res.error)
    assert 0 < len(rec) <= 201
