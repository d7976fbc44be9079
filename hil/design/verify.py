"""`hil design --verify`: the design's sweep as a SIL Monte Carlo (hil.sil_sweep), each
case's measured settling and overshoot against the sampled-data model's prediction for
the same parameters; with ``--hil`` the worst cases as lockstep HIL runs (`hil suite`),
whose specs compare them with their predictions."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hil.design import batch as bt
from hil.design.method import _batch
from hil.design.output import EDGE_PCT
from hil.design.spec import DesignSpec

TOLERANCE_PCT = 3.0  # the paper suites' tolerance on settling and overshoot vs predicted


def case_points(spec: DesignSpec, design: dict[str, float], values: list[dict[str, float]]
                ) -> tuple[np.ndarray, list[str]]:
    """The range point of each sweep case (the virtual mass from the DOB's mass)."""
    names = list(spec.ranges)
    nom = spec.nominal_point()
    pts = np.empty((len(values), len(names)))
    for i, v in enumerate(values):
        for j, k in enumerate(names):
            if k == "virtual_mass_kg":
                pts[i, j] = (v["firmware.mass_dob_kg"] / design["mass_dob_kg"]
                             * spec.nominal_mass_kg) if "firmware.mass_dob_kg" in v else nom[k]
            else:
                pts[i, j] = v.get(f"plant.{k}", nom[k])
    return pts, names


def predict_cases(spec: DesignSpec, design: dict[str, float], pts: np.ndarray,
                  names: list[str], chunk: int = 100
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Settling, overshoot and band-edge distance (batch.band_edge_distance) of every
    case, tick by tick (stride 1) as the specs measure."""
    st, ov, edge = (np.empty(len(pts)) for _ in range(3))
    for i0 in range(0, len(pts), chunk):
        b = _batch(spec, [design], pts[i0:i0 + chunk], names)
        t, y = bt.step_responses(b, spec.horizon_s, 1)
        ref = b.kt_n_per_a / b.kt_rfob
        s, o = bt.step_figures(t, y, ref)
        st[i0:i0 + chunk], ov[i0:i0 + chunk] = s, o
        edge[i0:i0 + chunk] = bt.band_edge_distance(y, ref)
    return st, ov, edge


def verify_sil(spec: DesignSpec, design: dict[str, float], sweep_file: Path, out: Path,
               workers: int | None = None) -> dict[str, Any]:
    from hil.sil_sweep import run_sweep_sil
    from hil.sweep import load_sweep

    sd = load_sweep(sweep_file)
    summary = run_sweep_sil(sd, out, workers)
    values = [c.values for c in sd.cases]
    pts, names = case_points(spec, design, values)
    pst, pov, edge = predict_cases(spec, design, pts, names)
    mst = np.full(len(values), np.nan)
    mov = np.full(len(values), np.nan)
    for i, c in enumerate(sd.cases):
        for m in summary["measurements"].get(c.name, []):
            if m["name"] == "settling" and m["value"] is not None:
                mst[i] = m["value"]
            elif m["name"] == "overshoot" and m["value"] is not None:
                mov[i] = m["value"]
    ok = np.isfinite(mst) & np.isfinite(pst)
    # settling is a last exit from a band: compare in time, with a tick of slack
    dst = np.abs(mst - pst)
    rel_st = np.where(ok, dst / np.maximum(pst, spec.period_s), np.inf)
    # where an extremum grazes the band's edge the settling time is ill-posed: such a case
    # counts when it settles no later than the worst case predicted over the range
    ill = edge < EDGE_PCT
    within_st = ok & ((rel_st <= TOLERANCE_PCT / 100) | (dst <= 1.5 * spec.period_s)
                      | (ill & (mst <= np.max(pst) + 2 * spec.period_s)))
    okv = np.isfinite(mov)
    dov = np.abs(mov - pov)
    within_ov = okv & ((dov <= TOLERANCE_PCT / 100 * np.maximum(pov, 1e-9)) | (dov <= 0.05))
    worst_i = int(np.nanargmax(np.where(np.isfinite(mst), mst, -1)))
    return {
        "cases": len(values), "passed": summary["passed"], "failed": summary["failed"],
        "errors": summary["errors"], "wall_s": summary["wall_s"],
        "settling_within_tolerance": int(within_st.sum()),
        "settling_ill_posed": int(ill.sum()),
        "overshoot_within_tolerance": int(within_ov.sum()),
        "max_settling_diff_s": float(np.nanmax(np.where(ok, dst, np.nan))) if ok.any()
        else None,
        "max_overshoot_diff_pct_points": float(np.nanmax(np.where(okv, dov, np.nan)))
        if okv.any() else None,
        "worst_measured_settling_s": float(mst[worst_i]),
        "predicted_there_s": float(pst[worst_i]),
        "worst_predicted_settling_s": float(np.max(pst)),
        "worst_measured_overshoot_pct": float(np.nanmax(mov)) if okv.any() else None,
        "worst_predicted_overshoot_pct": float(np.max(pov)),
        "worst_case_values": values[worst_i], "tolerance_pct": TOLERANCE_PCT,
        "sweep_json": str(out / "sweep.json"),
    }


def format_sil(v: dict[str, Any]) -> str:
    def f(x: Any) -> str:
        return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) \
            else f"{x:.4g}"
    return "\n".join([
        f"SIL Monte Carlo: {v['cases']} cases, {v['passed']} passed, {v['failed']} failed, "
        f"{v['errors']} errors in {v['wall_s']:.0f} s",
        f"  settling within {v['tolerance_pct']:g} % of the sampled-data prediction: "
        f"{v['settling_within_tolerance']} of {v['cases']} (largest difference "
        f"{f(v['max_settling_diff_s'])} s; {v['settling_ill_posed']} cases with an extremum "
        f"within {EDGE_PCT:g} % of the band's edge held to the worst case)",
        f"  overshoot within {v['tolerance_pct']:g} %: {v['overshoot_within_tolerance']} of "
        f"{v['cases']} (largest difference {f(v['max_overshoot_diff_pct_points'])} points)",
        f"  worst settling measured {f(v['worst_measured_settling_s'])} s (predicted there "
        f"{f(v['predicted_there_s'])} s; worst predicted {f(v['worst_predicted_settling_s'])} s)",
        f"  worst overshoot measured {f(v['worst_measured_overshoot_pct'])} % (worst predicted "
        f"{f(v['worst_predicted_overshoot_pct'])} %)"])
