import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant_emulator.errors import PlantError
from plant_emulator.physics import Plant, PlantParams

TS = 1e-4


def _rhs(p: PlantParams, u: float):
    wa = 2 * math.pi * p.amp_bandwidth_hz

    def f(_t, z):
        x, v, i = z
        d = x - p.contact_pos_m
        push = p.env_stiffness_n_per_m * d + p.env_damping_n_s_per_m * v
        force = max(0.0, push) if d > 0 else 0.0
        return [v, (p.kt_n_per_a * i - force) / p.mass_kg, wa * (u - i)]

    return f


def test_contact_step_matches_ode_solution():
    p = PlantParams()
    plant = Plant(p, TS)
    u = 0.05
    z = [0.0, 0.0, 0.0]
    for _ in range(200):
        plant.step(u)
    sol = solve_ivp(_rhs(p, u), (0, 200 * TS), z, rtol=1e-11, atol=1e-15, max_step=TS / 20)
    x, v, i = sol.y[:, -1]
    s = plant.state
    assert s.pos_m == pytest.approx(x, rel=1e-7, abs=1e-14)
    assert s.vel_m_per_s == pytest.approx(v, rel=1e-7, abs=1e-12)
    assert s.current_a == pytest.approx(i, rel=1e-7)


def test_free_motion_under_constant_current_is_exact():
    p = PlantParams(contact_pos_m=1.0)  # far away: no contact
    plant = Plant(p, TS)
    u = 0.01
    n = 1000
    for _ in range(n):
        plant.step(u)
    t = n * TS
    wa = 2 * math.pi * p.amp_bandwidth_hz
    a = p.kt_n_per_a * u / p.mass_kg
    # x(t) for i(t) = u (1 - e^{-wa t}): a (t^2/2 - t/wa + (1 - e^{-wa t})/wa^2)
    x = a * (t * t / 2 - t / wa + (1 - math.exp(-wa * t)) / wa**2)
    assert plant.state.pos_m == pytest.approx(x, rel=1e-9)
    assert plant.contact_force_n() == 0.0


def test_static_contact_force_equals_thrust():
    plant = Plant(PlantParams(), TS)
    for _ in range(40000):
        plant.step(0.1 / 15.0)
    assert plant.contact_force_n() == pytest.approx(0.1, rel=1e-6)
    assert plant.state.pos_m == pytest.approx(0.1 / 400.0, rel=1e-6)


def test_undamped_bounce_conserves_energy():
    # coast into an undamped spring and back out: speed after equals speed before
    p = PlantParams(env_damping_n_s_per_m=0.0, contact_pos_m=1e-4, initial_pos_m=0.0)
    plant = Plant(p, TS)
    plant.state.vel_m_per_s = 0.01
    plant.state.in_contact = False
    for _ in range(4000):
        plant.step(0.0)
    assert plant.mode_switches == 2
    assert plant.state.vel_m_per_s == pytest.approx(-0.01, rel=1e-9)
    assert not plant.state.in_contact


def test_damped_surface_lets_go_and_never_pulls():
    p = PlantParams()
    plant = Plant(p, TS)
    forces = []
    for k in range(3000):
        plant.step(0.2 if k < 1000 else -0.2)  # push, then pull away hard
        forces.append(plant.contact_force_n())
    assert min(forces) >= 0.0
    assert not plant.state.in_contact
    assert plant.state.pos_m < 0.0


def test_mass_change_takes_effect():
    p = PlantParams(contact_pos_m=1.0)
    a, b = Plant(PlantParams(contact_pos_m=1.0), TS), Plant(p, TS)
    b.set_mass(2.0)
    for _ in range(100):
        a.step(0.01)
        b.step(0.01)
    assert b.state.vel_m_per_s == pytest.approx(a.state.vel_m_per_s / 2, rel=1e-9)


def test_amplifier_limit_and_encoder():
    p = PlantParams(amp_current_limit_a=1.0, encoder_resolution_m=1e-6, contact_pos_m=1.0)
    plant = Plant(p, TS)
    for _ in range(1000):
        plant.step(50.0)
    assert plant.state.current_a == pytest.approx(1.0, rel=1e-6)
    enc = plant.encoder_pos_m()
    assert abs(enc - plant.state.pos_m) <= 0.5e-6
    assert round(enc / 1e-6) == pytest.approx(enc / 1e-6, abs=1e-6)


@pytest.mark.parametrize("key,value", [("mass_kg", -1.0), ("kt_n_per_a", 0.0),
                                       ("env_stiffness_n_per_m", -5.0),
                                       ("encoder_resolution_m", math.nan)])
def test_bad_parameters_are_named(key, value):
    with pytest.raises(PlantError, match=f"plant.{key}"):
        Plant(PlantParams(**{key: value}), TS)


def test_set_mass_rejects_nonpositive():
    with pytest.raises(PlantError, match="mass"):
        Plant(PlantParams(), TS).set_mass(0.0)


def test_truth_is_finite_over_long_run():
    plant = Plant(PlantParams(), TS)
    for _ in range(20000):
        plant.step(0.0066667)
    assert np.isfinite([plant.state.pos_m, plant.state.vel_m_per_s]).all()


@pytest.mark.parametrize("params", [{}, {"env_damping_n_s_per_m": 0.0, "contact_pos_m": 5e-5},
                                    {"contact_pos_m": 1.0, "amp_current_limit_a": 0.05},
                                    {"stroke_max_m": 1e-3, "contact_pos_m": 1.0}])
def test_fast_step_equals_the_full_matrix_step_and_returns_the_force(params):
    # the per-tick fast path leaves out phi's exact zeros only: bit-identical results
    fast, full = Plant(PlantParams(**params), TS), Plant(PlantParams(**params), TS)
    full._fast = None
    assert fast._fast is not None
    for k in range(6000):
        u = 0.3 * math.sin(k / 300.0) + (0.02 if k % 7 else -0.05)
        if k == 2000:
            fast.set_mass(0.7)
            full.set_mass(0.7)
            full._fast = None
        f = fast.step(u)
        full.step(u)
        assert f == fast.contact_force_n()
        assert (fast.state.pos_m, fast.state.vel_m_per_s, fast.state.current_a,
                fast.state.deflection_m, fast.state.in_contact) == (
            full.state.pos_m, full.state.vel_m_per_s, full.state.current_a,
            full.state.deflection_m, full.state.in_contact), k
    assert (fast.mode_switches, fast.saturated_ticks, fast.stroke_hits) == (
        full.mode_switches, full.saturated_ticks, full.stroke_hits)
