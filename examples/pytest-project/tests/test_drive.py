"""Tests of the drive through forcehil's ``hil_rig`` fixture (`pytest --fixtures` lists the
fixtures with their docs)."""

import pytest


def test_soft_object_holds_the_commanded_force(hil_rig):
    hil_rig.scenario("soft_object.toml")  # beside this file
    r = hil_rig.run()
    assert r.verdict == "PASS", [(m.name, m.outcome, m.detail) for m in r.measurements]
    force = r.signals.get("force_true_n")
    assert force.window(0.8, 1.0).mean() == pytest.approx(0.1, rel=0.02)


def test_force_recovers_after_a_mass_change(hil_rig):
    hil_rig.scenario("paper/table1/ktn1.0_mn1.0.toml")  # shipped with forcehil
    r = hil_rig.run(0.6, force_cmd_n=0.1,
                    events=[{"at_s": 0.15, "kind": "mass", "mass_kg": 1.2}])
    assert r.error is None, r.error
    truth, est = r.signals.get("force_true_n"), r.signals.get("force_hat_n")
    # the reaction force observer's estimate follows the true force
    assert abs(est.window(0.1, 0.149).mean() - truth.window(0.1, 0.149).mean()) < 0.01
    # the disturbance observer takes the heavier motor in: the force comes back
    ss = r.measure({"name": "after the change", "kind": "steady_state",
                    "signal": "force_true_n", "window_s": [0.4, 0.6], "expected": "ideal",
                    "tolerance_pct": 2})
    assert ss.outcome == "PASS", ss
