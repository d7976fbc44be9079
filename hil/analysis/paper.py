"""The paper's closed forms (Kurumatani and Katsura 2019), evaluated pointwise at s, and the
Table 2 / Figs. 13-15 experiment as model parameters.

The closed forms are the continuous, ideal-amplifier model: the tests check that the
interconnection of hil.analysis.model reproduces them as rational functions. When the
lead of eq. (21) is on, Q_rfob stands for Lead(s) Q_rfob(s), as in eq. (21).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil.analysis.model import CONTINUOUS, ModelParams

Array = np.ndarray


def q_dob(p: ModelParams, s: Array) -> Array:
    """eq. (9)."""
    return p.g_dob ** 2 / (s + p.g_dob) ** 2


def q_rfob(p: ModelParams, s: Array) -> Array:
    """eq. (10), times the lead of eq. (21) when it is on."""
    q = p.g_rfob ** 2 / (s + p.g_rfob) ** 2
    if p.lead:
        assert p.lead_gain is not None and p.lead_corner is not None
        q = q * (p.lead_gain * s + p.lead_corner) / (s + p.lead_corner)
    return q


def ze(p: ModelParams, s: Array) -> Array:
    return p.stiffness_n_per_m + p.damping_n_s_per_m * s


def eq1_x_over_u(p: ModelParams, s: Array) -> Array:
    """eq. (1): the DOB-based 2-DOF controller, u = F_cmd - F_hat to x."""
    qd, m, a = q_dob(p, s), p.mass_kg, p.alpha
    return p.cf * a * m / (qd * a * m * s ** 2 + (1 - qd) * (m * s ** 2 + ze(p, s)))


def eq4_x_over_u(p: ModelParams, s: Array) -> Array:
    """eq. (4): within the DOB's bandwidth the motor is a mass 1/Cf."""
    return 1.0 / (s ** 2 / p.cf)


def eq5_feedback(p: ModelParams, s: Array) -> Array:
    """eq. (5): -u/x = F_hat/x = Q_rfob ((Ktn_rfob/Kt) Ze + gamma M s^2)."""
    return q_rfob(p, s) * (p.kt_rfob / p.kt_n_per_a * ze(p, s) + p.gamma * p.mass_kg * s ** 2)


def eq12_dxf(p: ModelParams, s: Array) -> Array:
    """eq. (12); x / F_cmd = 1 / Dxf (eq. 11)."""
    qd, qr, m = q_dob(p, s), q_rfob(p, s), p.mass_kg
    kr = p.kt_rfob / p.kt_n_per_a
    return (qr * ((1 / p.cf + p.gamma * m) * s ** 2 + kr * ze(p, s))
            + (qd - qr) / p.cf * s ** 2
            + (1 - qd) / (p.alpha * p.cf) * (s ** 2 + ze(p, s) / m))


def fres_over_fcmd(p: ModelParams, s: Array) -> Array:
    """F_res / F_cmd = Ze / Dxf."""
    return ze(p, s) / eq12_dxf(p, s)


def _d1(p: ModelParams, s: Array) -> Array:
    qd = q_dob(p, s)
    return qd / p.cf * s ** 2 + (1 - qd) / (p.alpha * p.cf) * (s ** 2 + ze(p, s) / p.mass_kg)


def eq14_l1(p: ModelParams, s: Array) -> Array:
    """eq. (14)-(15)."""
    qr = q_rfob(p, s)
    return qr * (p.gamma * p.mass_kg * s ** 2 + p.kt_rfob / p.kt_n_per_a * ze(p, s)) / _d1(p, s)


def eq14_l1_product(p: ModelParams, s: Array) -> Array:
    """L1 the other way: eq. (1) times eq. (5) over Cf... i.e. (x/u) (F_hat/x)."""
    return eq1_x_over_u(p, s) * eq5_feedback(p, s)


def eq17_l2(p: ModelParams, s: Array) -> Array:
    """eq. (17)-(18)."""
    qd, qr, m = q_dob(p, s), q_rfob(p, s), p.mass_kg
    d2 = (qr * (1 / p.cf - p.mass_rfob) * s ** 2 + (qd - qr) / p.cf * s ** 2
          + (1 - qd) / (p.alpha * p.cf) * (s ** 2 + ze(p, s) / m))
    return p.kt_rfob / p.kt_n_per_a * qr * (m * s ** 2 + ze(p, s)) / d2


def eq19_l3(p: ModelParams, s: Array) -> Array:
    """eq. (19)-(20)."""
    qd, qr, m = q_dob(p, s), q_rfob(p, s), p.mass_kg
    kr = p.kt_rfob / p.kt_n_per_a
    d3 = (qr * ((1 / p.cf + kr * m) * s ** 2 + kr * ze(p, s)) + (qd - qr) / p.cf * s ** 2
          + (1 - qd) / (p.alpha * p.cf) * (s ** 2 + ze(p, s) / m))
    return -p.mass_rfob * qr * s ** 2 / d3


# -- Table 2, Figs. 13-15 ---------------------------------------------------------------

TABLE2 = {
    "mass_static_kg": 0.8, "kt_n_per_a": 4.3, "cf": 2.5, "g_dob": 1500.0, "g_rfob": 1000.0,
    "period_s": 55.6e-6, "amp_bandwidth_hz": 5000.0, "lead_gain": 1.25, "lead_corner": 30.14,
    "mass_rfob_ratio": 0.85,  # Mn_rfob = 0.85 Mv: the lower limit of the mass fluctuation
    "resonance_rad_s": 26.38, "virtual_masses_kg": (0.94, 0.80, 0.70), "force_cmd_n": 0.3,
}
TABLE2_DAMPING_N_S_PER_M = 10.8


def table2_params(mv: float, compensated: bool, stiffness: float | None = None,
                  damping: float | None = None) -> ModelParams:
    """The experiment of section 5 with virtual mass ``mv``: true mass Ms = 0.8 kg,
    Mn_dob = Mv; compensated: Mn_rfob = 0.85 Mv with the lead of eq. (21), else
    Mn_rfob = Mv without it."""
    t = TABLE2
    if stiffness is None or damping is None:
        env = table2_environment()
        stiffness = env["stiffness_n_per_m"] if stiffness is None else stiffness
        damping = env["damping_n_s_per_m"] if damping is None else damping
    return ModelParams(
        mass_kg=t["mass_static_kg"], kt_n_per_a=t["kt_n_per_a"],
        amp_bandwidth_hz=t["amp_bandwidth_hz"], stiffness_n_per_m=stiffness,
        damping_n_s_per_m=damping, period_s=t["period_s"], kt_dob=t["kt_n_per_a"],
        mass_dob=mv, kt_rfob=t["kt_n_per_a"],
        mass_rfob=t["mass_rfob_ratio"] * mv if compensated else mv,
        g_dob=t["g_dob"], g_rfob=t["g_rfob"], cf=t["cf"],
        lead_gain=t["lead_gain"] if compensated else None,
        lead_corner=t["lead_corner"] if compensated else None, force_cmd_n=t["force_cmd_n"])


def table2_environment(interpretation: str = "force_loop") -> dict[str, Any]:
    """Stiffness and damping of the Table 2 object, which the paper gives only as "an
    elastic object which has a resonance frequency of 26.38 rad/s when Mn_rfob is equal
    to the static motor mass".

    ``force_loop`` (default): the force loop of eqs. (7)-(8) with Q_rfob = 1 and
    Ktn_rfob = Kt. Mn_rfob = Ms makes gamma = 0, so Dm = s^2 / Cf and the loop is the
    mass 1/Cf on the spring K: w = sqrt(K Cf), K = w^2 / Cf = 26.38^2 / 2.5 = 278.4 N/m.
    ``closed_loop_pole``: K such that the dominant closed-loop pole pair of the full
    continuous model (Q filters, Mn_dob = Mn_rfob = Ms, no lead) has |s| = 26.38 rad/s.
    ``closed_loop_peak``: K such that |F_res / F_cmd| of that model peaks at 26.38 rad/s.
    The damping is the paper's only one, 10.8 N s/m of Table 1 (Table 2 gives none).
    """
    from scipy.optimize import brentq

    t = TABLE2
    w, cf, d = t["resonance_rad_s"], t["cf"], TABLE2_DAMPING_N_S_PER_M
    k0 = w * w / cf
    if interpretation == "force_loop":
        k = k0
    elif interpretation in ("closed_loop_pole", "closed_loop_peak"):
        def err(kk: float) -> float:
            p = table2_params(t["mass_static_kg"], False, kk, d)
            return _table2_freq(p, interpretation) - w
        k = brentq(err, 0.3 * k0, 3.0 * k0, xtol=1e-9 * k0)
    else:
        raise ValueError(f"unknown interpretation {interpretation!r}")
    zeta = d / (2 * math.sqrt(k / cf))
    return {"stiffness_n_per_m": float(k), "damping_n_s_per_m": d,
            "interpretation": interpretation, "resonance_rad_s": w,
            "force_loop_damping_ratio": zeta}


def _table2_freq(p: ModelParams, how: str) -> float:
    from hil.analysis.model import closed_loop
    from hil.analysis.response import _resonance

    if how == "closed_loop_pole":
        poles = np.asarray(closed_loop(p, CONTINUOUS, amp=False).poles())
        cx = poles[poles.imag > 1e-9]
        return float(np.abs(cx[np.argmax(cx.real)]))
    wr, _ = _resonance(p, CONTINUOUS, False)
    return math.nan if wr is None else wr


def table2_margins(interpretation: str = "force_loop") -> list[dict[str, Any]]:
    """Phase (and gain) margins of L1-L3 for the three virtual masses, both variants,
    continuous (paper, ideal amplifier) and sampled (Ts = 55.6 us, 5 kHz amplifier)."""
    from hil.analysis.metrics import loop_margins
    from hil.analysis.model import LOOPS, SAMPLED, open_loop
    from hil.analysis.response import predict_model

    env = table2_environment(interpretation)
    rows = []
    for mv in TABLE2["virtual_masses_kg"]:
        for comp in (True, False):
            p = table2_params(mv, comp, env["stiffness_n_per_m"], env["damping_n_s_per_m"])
            row: dict[str, Any] = {"mv_kg": mv, "compensated": comp,
                                   "mass_rfob_kg": p.mass_rfob, "lead": p.lead}
            for kind, amp in ((CONTINUOUS, False), (SAMPLED, True)):
                for loop in LOOPS:
                    m = loop_margins(open_loop(p, kind, loop, amp))
                    row[f"{kind}_{loop}_pm_deg"] = m.phase_margin_deg
                    row[f"{kind}_{loop}_wc_rad_s"] = m.gain_crossover_rad_s
                    row[f"{kind}_{loop}_gm_db"] = m.gain_margin_db
            s = predict_model(p, SAMPLED, True, 2.0)
            row["sampled_settling_s"] = s.settling_time_s
            row["sampled_overshoot_pct"] = s.overshoot_pct
            row["sampled_resonance_rad_s"] = s.resonance_rad_s
            rows.append(row)
    return rows
