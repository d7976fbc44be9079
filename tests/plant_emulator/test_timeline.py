import math

import pytest

from plant_emulator.physics import Plant, PlantParams
from plant_emulator.timeline import Timeline, TimelineEvent

TS = 1e-4


def _run(tl: Timeline, plant: Plant, n: int, u: float = 0.0):
    out = []
    for k in range(n):
        acts = [] if tl.idle(k) else tl.actions(k, plant)
        out.append((k, acts, tl.force_cmd_n))
        plant.step(u)
    return out


def test_step_then_ramp_then_sine():
    tl = Timeline([TimelineEvent("enable", at_tick=0), TimelineEvent("force", 0.1, at_tick=0),
                   TimelineEvent("force_ramp", 0.3, at_tick=10, duration_ticks=10),
                   TimelineEvent("force_sine", 0.3, at_tick=100, duration_ticks=100,
                                 amplitude=0.05, f0_hz=100.0)], TS)
    out = _run(tl, Plant(PlantParams(), TS), 300)
    f = [x[2] for x in out]
    assert f[0] == 0.1 and f[9] == 0.1
    assert f[15] == pytest.approx(0.2)
    assert f[20] == pytest.approx(0.3) and f[50] == pytest.approx(0.3)
    assert f[125] == pytest.approx(0.3 + 0.05 * math.sin(2 * math.pi * 100 * 25 * TS))
    assert f[250] == pytest.approx(0.3)  # ends on its offset
    assert [x[1] for x in tl.fired] == ["enable", "force", "force_ramp", "force_sine"]
    # a command goes out only on ticks where something changes
    assert all(not out[k][1] for k in range(21, 100))


def test_chirp_frequency_sweeps():
    tl = Timeline([TimelineEvent("force_chirp", 0.0, at_tick=0, duration_ticks=10000,
                                 amplitude=1.0, f0_hz=1.0, f1_hz=21.0)], TS)
    out = _run(tl, Plant(PlantParams(contact_pos_m=1.0), TS), 10001)
    f = [x[2] for x in out]
    crossings = [k for k in range(1, len(f)) if f[k - 1] < 0 <= f[k]]
    # phase = 2 pi (t + 10 t^2): 11 cycles in 1 s
    assert len(crossings) == pytest.approx(11, abs=1)


def test_condition_with_delay_fires_after_contact():
    # start 1 mm away, push: the mass event fires 100 ticks after contact
    p = Plant(PlantParams(contact_pos_m=1e-4, initial_pos_m=0.0), TS)
    tl = Timeline([TimelineEvent("mass", 2.0, when="contact", delay_ticks=100)], TS)
    first_contact = None
    for k in range(3000):
        if first_contact is None and p.state.in_contact:
            first_contact = k
        for a in ([] if tl.idle(k) else tl.actions(k, p)):
            if a.kind == "mass":
                p.set_mass(a.value)
        p.step(0.05)
    assert first_contact is not None
    assert tl.fired == [(first_contact + 100, "mass", "")]
    assert p.params.mass_kg == 2.0


def test_threshold_condition_parses_and_rejects():
    assert Timeline.parse_condition("force_true_n >= 0.05") == ("force_true_n", ">=", 0.05)
    assert Timeline.parse_condition("force_true_n ~ 1") is None
    assert Timeline.parse_condition("speed > 1") is None


def test_mass_ramp():
    p = Plant(PlantParams(), TS)
    tl = Timeline([TimelineEvent("mass_ramp", 2.0, at_tick=0, duration_ticks=10)], TS)
    masses = []
    for k in range(20):
        for a in ([] if tl.idle(k) else tl.actions(k, p)):
            p.set_mass(a.value)
        masses.append(p.params.mass_kg)
    assert masses[5] == pytest.approx(1.5) and masses[-1] == pytest.approx(2.0)


def test_end_event_stops_the_lockstep_loop():
    import socket

    from plant_emulator.lockstep import TickRecord, run_lockstep
    from tests.plant_emulator.mock_drive import MockDrive
    from tests.plant_emulator.test_lockstep import _PairBus

    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    MockDrive(b, kt_n=15.0, m_n=1.0, kt_rfob=15.0, m_rfob=1.0, g_dob=1500.0, g_rfob=1000.0,
              cf=1.5, ts=TS).start()
    # push, then pull away: the end event fires once the motor has left the object
    tl = Timeline([TimelineEvent("enable", at_tick=0), TimelineEvent("force", 0.1, at_tick=0),
                   TimelineEvent("disable", at_tick=500),
                   TimelineEvent("end", when="pos_m < -0.0001")], TS)
    rec = TickRecord()
    res = run_lockstep(_PairBus(a), Plant(PlantParams(), TS), 5000, tl, rec, [])  # type: ignore[arg-type]
    assert res.error is None and tl.ended
    assert 500 < res.ticks_done < 5000
    assert tl.fired[-1][1] == "end" and tl.fired[-1][0] == res.ticks_done
