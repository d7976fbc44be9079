"""The control model's prediction for a scenario, as the specs and reports use it.

python-control is slow to import (inside the test VM, most of a minute), so the CLI
computes predictions on the host before a run moves into the VM and leaves them in the
run's folder (``prediction.json``); the run reads them back. The file records the
scenario's parameters, so a stale one is never used.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from hil import paths
from hil.scenario import Scenario

PREDICTION_FILE = "prediction.json"
PREDICTED_KINDS = ("envelope",)
# predictions by scenario digest, shared by runs (and visible inside the test VM)
CACHE_DIR = paths.build_root() / "predictions"


def needs_prediction(scn: Scenario) -> bool:
    return any(s.kind in PREDICTED_KINDS or "relative_to" in s.params
               or s.params.get("expected") == "predicted" for s in scn.specs)


def scenario_digest(scn: Scenario) -> str:
    data = json.dumps({"plant": vars(scn.plant), "firmware": scn.firmware,
                       "events": [(e.kind, e.value, e.at_s, e.when, e.delay_s, e.extra)
                                  for e in scn.events], "duration_s": scn.duration_s},
                      sort_keys=True, default=str)
    return hashlib.sha256(data.encode()).hexdigest()[:16]


def compute(scn: Scenario) -> dict[str, Any]:
    """The sampled-data model's numbers plus its response on the tick grid."""
    import numpy as np

    from hil.analysis import predict, step_response

    pr = predict(scn, boundary=False)
    s = pr.sampled
    t0 = max([e.at_s for e in scn.events if e.kind == "force" and e.at_s is not None],
             default=0.0)
    t, y = step_response(scn, scn.duration_s - t0)
    dc = pr.params.ideal_force_gain
    out = {
        "digest": scenario_digest(scn),
        "model": "sampled",
        "steady_state_n": pr.steady_state_n,
        "settling_time_s": pr.settling_time_s,
        "rise_time_s": pr.rise_time_s,
        "peak_time_s": pr.peak_time_s,
        "overshoot_pct": pr.overshoot_pct,
        "stable": pr.stable,
        "resonance_hz": None if s.resonance_rad_s is None else s.resonance_rad_s / (2 * math.pi),
        "resonance_peak": None if s.resonance_peak_db is None else
        abs(dc) * 10 ** (s.resonance_peak_db / 20),
        "step": {"t_s": (np.asarray(t) + t0).tolist(), "force_n": np.asarray(y).tolist()},
        "full": pr.to_dict(),
    }
    return out


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x


def prepare(scn: Scenario, out_dir: Path, force: bool = False,
            in_vm_too: bool = False) -> dict[str, Any] | None:
    """Compute (or reuse) the prediction the scenario's specs need; None if none need one.
    ``force``: even if no spec needs it; ``in_vm_too``: compute it inside the VM as well
    (slow there; for a user who asks for the prediction itself)."""
    if not (force or needs_prediction(scn)):
        return None
    cached = load(scn, out_dir)
    if cached is not None:
        return cached
    cache = CACHE_DIR / f"{scenario_digest(scn)}.json"
    if cache.exists():
        text = cache.read_text()
        pred = json.loads(text)
    elif os.environ.get("FORCEHIL_IN_VM") == "1" and not in_vm_too:
        # minutes under emulation: the host computes predictions before it enters the VM
        # (`hil run`/`hil suite` do, `python -m hil.predictions` fills the cache); without
        # one, the specs that compare with it are UNSET and say so
        return None
    else:
        pred = _clean(compute(scn))
        text = json.dumps(pred)
        try:
            CACHE_DIR.mkdir(parents=True, exist_ok=True)
            tmp = cache.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(text)
            tmp.replace(cache)
        except OSError:
            pass  # a read-only tree: the run folder still gets its copy
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / PREDICTION_FILE).write_text(text)
    return pred


def load(scn: Scenario, out_dir: Path) -> dict[str, Any] | None:
    f = out_dir / PREDICTION_FILE
    if not f.exists():
        return None
    try:
        data = json.loads(f.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if data.get("digest") == scenario_digest(scn) else None


def main(argv: list[str] | None = None) -> int:
    """`python -m hil.predictions PATH...`: fill the cache for every scenario under PATH
    (files or folders) whose specs need a prediction: the test VM then reads them."""
    from hil.errors import HilError
    from hil.scenario import load_scenario

    n = 0
    for arg in argv if argv is not None else sys.argv[1:]:
        p = Path(arg)
        files = sorted(p.rglob("*.toml")) if p.is_dir() else [p]
        for f in files:
            if f.name == "suite.toml":
                continue
            try:
                scn = load_scenario(f)
            except HilError:
                continue  # base files and broken test data are not runs
            if needs_prediction(scn) and not (CACHE_DIR / f"{scenario_digest(scn)}.json"
                                              ).exists():
                prepare(scn, CACHE_DIR / "runs" / scn.name)
                n += 1
    print(f"predictions: {n} computed, cache {CACHE_DIR}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
