"""An example of a HIL test written with the pytest plugin's ``hil_rig`` fixture.

A short Table 1 run over vcan: a force step, the motor mass changed half way, checks on
the trace's signals and on the model's prediction. Run it with
`python -m hil.vcan exec -- python -m pytest -m hil tests/hil/test_plugin_example.py`.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.hil


def test_force_step_with_a_mass_change(hil_rig) -> None:
    hil_rig.scenario("scenarios/paper/table1/ktn1.0_mn1.0.toml")
    r = hil_rig.run(0.3, force_cmd_n=0.1,
                    events=[{"at_s": 0.15, "kind": "mass", "mass_kg": 1.2}])
    assert r.error is None, r.error
    assert r.trace_path.exists()

    truth = r.signals.get("force_true_n")
    mass = r.signals.get("mass_kg")
    est = r.signals.get("force_hat_n")
    assert truth is not None and mass is not None and est is not None
    assert len(truth.t_s) == 3000  # 0.3 s of 100 us ticks
    assert mass.window(0.0, 0.149).max() == pytest.approx(1.0)
    assert mass.window(0.151, 0.3).min() == pytest.approx(1.2)
    assert np.all(np.isfinite(truth.values))
    # the RFOB's estimate follows the true force before the mass changes
    assert abs(est.window(0.1, 0.149).mean() - truth.window(0.1, 0.149).mean()) < 0.01

    # before the mass change the run is the model's step response, tick for tick
    p = r.prediction()
    t_pred, f_pred = np.asarray(p["step"]["t_s"]), np.asarray(p["step"]["force_n"])
    assert p["steady_state_n"] == pytest.approx(0.1)
    ahead = truth.t_s < 0.15
    dev = np.abs(truth.values[ahead] - np.interp(truth.t_s[ahead], t_pred, f_pred))
    assert dev.max() < 0.02 * 0.1  # within 2 % of F_cmd, as the Table 1 envelope spec

    # the same as specs, judged on the trace (still ringing at 0.15 s: compare with the
    # model over the window, not with the final value)
    in_window = (t_pred >= 0.1) & (t_pred <= 0.15)
    mean = r.measure({"name": "mean", "kind": "steady_state", "signal": "force_true_n",
                      "window_s": [0.1, 0.15], "expected": float(f_pred[in_window].mean()),
                      "tolerance_pct": 2.0})
    assert mean.outcome == "PASS", mean
    env = r.measure({"name": "envelope", "kind": "envelope", "signal": "force_true_n",
                     "window_s": [0.0, 0.149], "tolerance_pct": 2.0})
    assert env.outcome == "PASS", env
