"""Sweep expansion (no CAN), and a small sweep over real vcan on two buses (HIL)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hil.errors import ScenarioError
from hil.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[2]
BASE = ROOT / "scenarios" / "paper" / "table1" / "base.toml"


def _write(tmp_path: Path, sweep: str, duration: float = 0.3) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(f'[scenario]\nbase = "{BASE}"\nname = "small"\nduration_s = {duration}\n'
                 # 0.3 s has not settled: loose limits, the sweep is what is under test
                 '[[specs]]\nname = "overshoot"\nkind = "overshoot"\nsignal = "force_true_n"\n'
                 'expected = "ideal"\nmax_pct = 100.0\n'
                 '[[specs]]\nname = "ss"\nkind = "steady_state"\nsignal = "force_true_n"\n'
                 f'window_s = [0.0, {duration}]\nexpected = "ideal"\ntolerance_pct = 100.0\n'
                 + sweep)
    return f


def test_grid_is_the_product_of_its_axes(tmp_path):
    f = _write(tmp_path, '[sweep]\nkind = "grid"\n[[sweep.params]]\nkey = "plant.mass_kg"\n'
               'values = [0.8, 1.0]\n[[sweep.params]]\nkey = "firmware.mass_rfob_kg"\n'
               'values = [0.8, 1.0, 1.2]\n')
    sd = load_sweep(f)
    assert len(sd.cases) == 6
    assert sd.cases[5].values == {"plant.mass_kg": 1.0, "firmware.mass_rfob_kg": 1.2}


def test_monte_carlo_is_seeded_and_within_bounds(tmp_path):
    text = ('[sweep]\nkind = "monte_carlo"\ncases = 50\nseed = 7\n[[sweep.params]]\n'
            'key = "plant.mass_kg"\nlow = 0.8\nhigh = 1.2\n')
    a, b = load_sweep(_write(tmp_path, text)), load_sweep(_write(tmp_path, text))
    va = [c.values["plant.mass_kg"] for c in a.cases]
    assert va == [c.values["plant.mass_kg"] for c in b.cases]
    assert all(0.8 <= v <= 1.2 for v in va) and len(set(va)) == 50


@pytest.mark.parametrize("text,key", [
    ('[sweep]\nkind = "random"\n', "sweep.kind"),
    ('[sweep]\nkind = "grid"\n', "sweep.params"),
    ('[sweep]\nkind = "grid"\n[[sweep.params]]\nkey = "plant.mass_kg"\nvalues = [-1.0]\n',
     "plant.mass_kg"),
    ('[sweep]\nkind = "monte_carlo"\ncases = 0\n[[sweep.params]]\nkey = "plant.mass_kg"\n'
     'low = 0.8\nhigh = 1.2\n', "sweep.cases"),
])
def test_bad_sweeps_are_named(tmp_path, text, key):
    with pytest.raises(ScenarioError) as ei:
        load_sweep(_write(tmp_path, text))
    assert ei.value.key == key


@pytest.mark.hil
def test_small_sweep_on_two_buses(tmp_path, firmware_exe):
    f = _write(tmp_path, '[sweep]\nkind = "grid"\n[[sweep.params]]\nkey = "plant.mass_kg"\n'
               'values = [0.8, 0.9, 1.1, 1.2]\n')
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "hil.cli", "sweep", str(f), "--out", str(out),
                        "--parallel", "2"], cwd=ROOT, capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.loads((out / "sweep.json").read_text())
    assert s["passed"] == 4 and s["parallel_buses"] == 2
    # each case ran on its own bus: worker i on vcan<i>
    channels = {json.loads((out / c["case"] / "summary.json").read_text())["metadata"]["channel"]
                for c in s["matrix"]}
    assert channels == {"vcan0", "vcan1"}
    assert "4 passed, 0 failed" in r.stdout
