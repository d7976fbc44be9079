"""Bus fault injection: the injector on its own, and in the lockstep loop against MockDrive."""

from __future__ import annotations

import socket

import pytest

from plant_emulator.faults import LOW_BIT_SPAN, VALUE_BIT_MIN, FaultInjector, FaultSpec
from plant_emulator.lockstep import CAN_FRAME, TickRecord, run_lockstep
from plant_emulator.physics import Plant, PlantParams
from plant_emulator.timeline import Timeline, TimelineEvent
from protocols import frame_id
from protocols.codec import MessageCodec
from tests.plant_emulator.mock_drive import MockDrive

TS = 1e-4


class _SentFrames:
    """A socket that keeps what the loop sent (the loop keeps no frames on its clean path)."""

    def __init__(self, sock: socket.socket) -> None:
        self._sock = sock
        self.sent: list[bytes] = []

    def send(self, buf: bytes) -> int:
        self.sent.append(bytes(buf))
        return self._sock.send(buf)

    def __getattr__(self, name: str) -> object:
        return getattr(self._sock, name)


_SENSOR = MessageCodec("SENSOR")
_POS = _SENSOR.signal("pos_m")


def _sensor(tick: int) -> bytes:
    return _SENSOR.encode({"tick": tick, "pos_m": 1234e-11})


def test_outgoing_drop_duplicate_delay_reorder():
    fired: list[tuple[int, str, str]] = []
    fx = FaultInjector(fired)
    fx.start(FaultSpec("duplicate", 10, 12, message="SENSOR", label="dup"), 10)
    assert [c for _, c in fx.outgoing(10, "SENSOR", _sensor(10))] == [True, True]
    # the drive answers the first copy only
    assert fx.classify_sensor(_sensor(10), True) == ("expect", 10)
    assert fx.classify_sensor(_sensor(10), True) == ("none", 10)
    fx.begin_tick(12)
    assert fired == [(12, "duplicate_end", "dup")]
    fx.start(FaultSpec("delay", 12, 14, message="SENSOR", delay_ticks=3), 12)
    assert fx.outgoing(12, "SENSOR", _sensor(12)) == []
    assert fx.due(14) == ([], [])
    assert fx.due(15) == ([("SENSOR", _sensor(12))], [])
    fx.begin_tick(14)
    fx.start(FaultSpec("reorder", 14, 15, message="COMMAND"), 14)
    assert fx.outgoing(14, "COMMAND", b"c" * 8) == []
    assert fx.due(15) == ([], [("COMMAND", b"c" * 8)])  # after tick 15's own frames


def test_rate_is_seeded_and_reproducible():
    def hits(seed: int) -> list[bool]:
        fx = FaultInjector([])
        fx.start(FaultSpec("drop", 0, 100, message="SENSOR", rate=0.3, seed=seed), 0)
        return [fx.outgoing(k, "SENSOR", _sensor(k)) == [] for k in range(100)]
    assert hits(7) == hits(7)
    assert hits(7) != hits(8)
    assert 15 <= sum(hits(7)) <= 45


def test_corruption_modes():
    fx = FaultInjector([])
    fx.start(FaultSpec("corrupt", 0, 9, message="SENSOR", corruption="length", seed=1), 0)
    ((d, clean),) = fx.outgoing(0, "SENSOR", _sensor(0))
    assert len(d) < 8 and not clean
    assert fx.classify_sensor(d, clean) == ("none", -1)
    # "value": a high position bit flipped at the source, the frame protected after it
    fx = FaultInjector([])
    fx.start(FaultSpec("corrupt", 0, 9, message="SENSOR", corruption="value", seed=1), 0)
    ((d, _),) = fx.outgoing(0, "SENSOR", _sensor(0))
    diff = int.from_bytes(d[:7], "little") ^ int.from_bytes(_sensor(0)[:7], "little")
    assert diff.bit_count() == 1 and diff >= 1 << VALUE_BIT_MIN  # a position bit, a big jump
    assert _SENSOR.e2e_problem(d) is None
    # its CRC holds: the drive's sequence is unknown until an answer comes
    assert fx.classify_sensor(d, False)[0] == "maybe"
    assert fx.classify_sensor(_sensor(1), True)[0] == "maybe"


def test_low_bit_corruption_fails_the_crc_and_leaves_the_sequence_known():
    fx = FaultInjector([])
    fx.start(FaultSpec("corrupt", 0, 9, message="SENSOR", corruption="low_bit", seed=1), 0)
    fx.acc = 4
    for k in range(5, 25):
        ((d, clean),) = fx.outgoing(k, "SENSOR", _sensor(k))
        diff = int.from_bytes(d, "little") ^ int.from_bytes(_sensor(k), "little")
        assert diff.bit_count() == 1
        assert 1 << _POS.start <= diff < 1 << (_POS.start + LOW_BIT_SPAN)  # <= 5.2 um
        assert "CRC" in (_SENSOR.e2e_problem(d) or "")
        assert fx.classify_sensor(d, clean) == ("none", k)  # the drive will not answer it
    assert fx.classify_sensor(_sensor(25), True) == ("expect", 25)


def test_corrupted_actuation_is_not_applied():
    act = MessageCodec("ACTUATION")
    fx = FaultInjector([])
    fx.start(FaultSpec("corrupt", 0, 9, message="ACTUATION", corruption="bits", n_bits=1,
                       seed=3), 0)

    def decode(d: bytes) -> tuple[int, float]:
        v = act.decode(d)
        return int(v["tick"]), float(v["i_ref_a"])

    for k in range(5):
        d = act.encode({"tick": k, "i_ref_a": 0.5, "state": 2})
        assert fx.actuation(k, 0.5, d, decode) is None  # hold the previous current
    assert fx.stats.corrupt_actuations == 0


def test_silence_and_starving_babble_send_nothing():
    fx = FaultInjector([])
    fx.start(FaultSpec("babble", 0, 5, can_id=0, per_tick=3), 0)
    assert fx.babble() == [(0, b"\xff" * 8)] * 3
    assert fx.outgoing(0, "SENSOR", _sensor(0)) == []
    fx.start(FaultSpec("bus_silence", 0, 5), 0)
    assert fx.outgoing(0, "COMMAND", b"x" * 8) == []


class _PairBus:
    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.node_id = 1
        self.ids = {m: frame_id(m, 1) for m in ("SENSOR", "ACTUATION", "COMMAND")}
        self._cmd = MessageCodec("COMMAND")

    def encode_command(self, mode: int, force_cmd_n: float, clear_fault: bool = False) -> bytes:
        return self._cmd.encode({"mode": mode, "clear_fault": int(clear_fault), "seq": 1,
                                 "force_cmd_n": force_cmd_n})

    def send_command(self, mode: int, force_cmd_n: float, clear_fault: bool = False) -> bytes:
        data = self.encode_command(mode, force_cmd_n, clear_fault)
        self.sock.send(CAN_FRAME.pack(self.ids["COMMAND"], 8, data))
        return data


@pytest.mark.parametrize("kind,extra", [("drop", {}), ("delay", {"delay_ticks": 2}),
                                        ("duplicate", {}), ("reorder", {})])
def test_lockstep_sensor_fault_window_with_mock_drive(kind, extra):
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    MockDrive(b, kt_n=15.0, m_n=1.0, kt_rfob=15.0, m_rfob=1.0, g_dob=1500.0, g_rfob=1000.0,
              cf=1.5, ts=TS).start()
    spec = FaultSpec(kind, 0, 0, message="SENSOR", **extra)
    tl = Timeline([TimelineEvent("enable", at_tick=0), TimelineEvent("force", 0.1, at_tick=0),
                   TimelineEvent(kind, at_tick=100, duration_ticks=50, label=kind,
                                 fault=spec)], TS)
    rec, frames = TickRecord(), []
    bus = _PairBus(a)
    wire = _SentFrames(a)
    bus.sock = wire  # type: ignore[assignment]
    res = run_lockstep(bus, Plant(PlantParams(), TS), 400, tl, rec, frames,  # type: ignore[arg-type]
                       ack_timeout_s=2.0)
    assert res.error is None and res.ticks_done == 400
    assert (100, kind, kind) in tl.fired and (150, f"{kind}_end", kind) in tl.fired
    assert res.faults is not None
    sensor_id = frame_id("SENSOR", 1)
    sensor_tx = sum(1 for b in wire.sent if CAN_FRAME.unpack(b)[0] == sensor_id)
    if kind == "drop":
        assert res.faults.missed_actuations == 50 and sensor_tx == 350
    elif kind == "duplicate":
        assert sensor_tx == 450 and res.faults.missed_actuations == 0
    else:
        assert sensor_tx == 400
    assert len(rec.drive_state) == 400
    assert all(x == x for x in rec.force_true_n)  # finite, the loop kept control


def test_stroke_end_is_a_hard_stop_and_saturation_is_counted():
    p = Plant(PlantParams(contact_pos_m=1.0, stroke_max_m=0.001, amp_current_limit_a=1.0), TS)
    for _ in range(2000):
        p.step(5.0)  # beyond the 1 A limit: saturated every tick
    assert p.state.pos_m == pytest.approx(0.001)
    assert p.state.vel_m_per_s == 0.0
    assert p.stroke_hits == 1 and p.stroke_violation
    assert p.saturated_ticks == 2000
