"""Linear models of the force loop: the paper's continuous one and the firmware's sampled one.

Both are assembled with ``control.interconnect`` from the same named blocks, so that the
closed loop and the three loop breakings of the paper (L1 eq. 14, L2 eq. 17, L3 eq. 19)
come from one wiring:

    plant   i_ref -> x, F            (M s^2 + D s + K) x = Kt i,  i = amp(s) i_ref
    delay   i_ref -> i_prev          z^-1 in the sampled model, identity in the paper's
    dob     i_prev, x -> thr_d, acc_d    Ktn_dob Q_dob [i_prev],  Mn_dob Q_dob s^2 [x]
    rfob    i_prev, x -> thr_r, acc_r    same with Q_rfob, Ktn_rfob, Mn_rfob
    lead    thr_r, acc_r -> F_hat    Lead [thr_r - acc_r]  (identity when lead is off)
    ctrl    F_cmd, F_hat, thr_d, acc_d -> i_ref
            i_ref = (Mn_dob Cf (F_cmd - F_hat) + thr_d - acc_d) / Ktn_dob

The sampled model mirrors firmware_c/core: each filter is the Tustin image computed as
qfilter.c / lead_filter.c do (in double), realized in transposed direct form II, which is
the observable canonical form used here; the plant is its ZOH discretization over Ts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import control

    from hil.scenario import Scenario

CONTINUOUS, SAMPLED = "continuous", "sampled"
LOOPS = ("L1", "L2", "L3")


@dataclass(frozen=True)
class ModelParams:
    """Everything the linear model needs; names follow the paper."""

    mass_kg: float            # M, true
    kt_n_per_a: float         # Kt, true
    amp_bandwidth_hz: float   # first-order current amplifier
    stiffness_n_per_m: float  # Ze = K + D s
    damping_n_s_per_m: float
    period_s: float           # Ts
    kt_dob: float
    mass_dob: float
    kt_rfob: float
    mass_rfob: float
    g_dob: float
    g_rfob: float
    cf: float
    lead_gain: float | None = None   # (a s + w) / (s + w) when set
    lead_corner: float | None = None
    force_cmd_n: float = 1.0         # the step the metrics refer to

    @classmethod
    def from_scenario(cls, scn: Scenario) -> ModelParams:
        p, fw = scn.plant, scn.firmware
        lead = bool(fw["lead_enabled"])
        return cls(
            mass_kg=p.mass_kg, kt_n_per_a=p.kt_n_per_a, amp_bandwidth_hz=p.amp_bandwidth_hz,
            stiffness_n_per_m=p.env_stiffness_n_per_m, damping_n_s_per_m=p.env_damping_n_s_per_m,
            period_s=fw["period_s"], kt_dob=fw["kt_dob_n_per_a"], mass_dob=fw["mass_dob_kg"],
            kt_rfob=fw["kt_rfob_n_per_a"], mass_rfob=fw["mass_rfob_kg"],
            g_dob=fw["g_dob_rad_per_s"], g_rfob=fw["g_rfob_rad_per_s"],
            cf=fw["force_gain_per_kg"],
            lead_gain=fw["lead_gain"] if lead else None,
            lead_corner=fw["lead_corner_rad_per_s"] if lead else None,
            force_cmd_n=scn.final_force_cmd_n() or 1.0)

    def with_(self, **kw: Any) -> ModelParams:
        return replace(self, **kw)

    @property
    def lead(self) -> bool:
        return self.lead_gain is not None and self.lead_corner is not None

    @property
    def alpha(self) -> float:
        """eq. (3): (Kt / Ktn_dob) (Mn_dob / M)."""
        return self.kt_n_per_a / self.kt_dob * self.mass_dob / self.mass_kg

    @property
    def gamma(self) -> float:
        """eq. (6): Ktn_rfob / Kt - Mn_rfob / M."""
        return self.kt_rfob / self.kt_n_per_a - self.mass_rfob / self.mass_kg

    @property
    def ideal_force_gain(self) -> float:
        """F_res / F_cmd at DC: Kt / Ktn_rfob (eq. 5 at s = 0)."""
        return self.kt_n_per_a / self.kt_rfob

    @property
    def eq13_mass_rfob_limit(self) -> float:
        """eq. (13): stable only if Mn_rfob < 1/Cf + (Ktn_rfob / Kt) M."""
        return (1.0 / self.cf if self.cf > 0 else math.inf) + self.kt_rfob / self.kt_n_per_a \
            * self.mass_kg


# -- discrete filter designs, as the firmware computes them (qfilter.c, lead_filter.c) ----

def tustin_biquad(num: tuple[float, float, float], den: tuple[float, float, float],
                  ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(B2 s^2 + B1 s + B0) / (A2 s^2 + A1 s + A0) -> (b0, b1, b2), (1, a1, a2); no prewarp."""
    b2c, b1c, b0c = num
    a2c, a1c, a0c = den
    k = 2.0 / ts
    k2 = k * k
    n = np.array([b2c * k2 + b1c * k + b0c, 2 * (b0c - b2c * k2), b2c * k2 - b1c * k + b0c])
    d = np.array([a2c * k2 + a1c * k + a0c, 2 * (a0c - a2c * k2), a2c * k2 - a1c * k + a0c])
    return n / d[0], d / d[0]


def q_lowpass_z(g: float, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """g^2/(s+g)^2, numerator k (1 + z^-1)^2 with k from the denominator: DC gain exactly 1."""
    _, a = tustin_biquad((0.0, 0.0, g * g), (1.0, 2 * g, g * g), ts)
    k = a.sum() / 4.0
    return np.array([k, 2 * k, k]), a


def q_accel_z(g: float, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """g^2 s^2/(s+g)^2, numerator b0 (1 - z^-1)^2 (the firmware's difference-input form)."""
    b, a = tustin_biquad((g * g, 0.0, 0.0), (1.0, 2 * g, g * g), ts)
    return b[0] * np.array([1.0, -2.0, 1.0]), a


def lead_z(gain: float, corner: float, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(a s + w)/(s + w); b1 from the rounded b0, a1 so that the DC gain is exactly 1."""
    k = 2.0 / ts
    d0 = k + corner
    b0 = (gain * k + corner) / d0
    a1 = (corner - k) / d0
    return np.array([b0, (1.0 + a1) - b0]), np.array([1.0, a1])


# -- realizations --------------------------------------------------------------------------

def _observable(nums: list[np.ndarray], den: np.ndarray) -> tuple[np.ndarray, ...]:
    """Multi-input, one-output observable canonical form of sum_j nums[j]/den u_j.

    Coefficients in descending powers (s) or ascending powers of z^-1 (identical arrays);
    in z this is exactly the firmware's transposed direct form II.
    """
    den = np.asarray(den, float)
    n = len(den) - 1
    a = den[1:] / den[0]
    amat = np.zeros((n, n))
    amat[:, 0] = -a
    amat[: n - 1, 1:] = np.eye(n - 1)
    bmat = np.zeros((n, len(nums)))
    dmat = np.zeros((1, len(nums)))
    for j, num in enumerate(nums):
        num = np.concatenate([np.zeros(n + 1 - len(num)), np.asarray(num, float)]) / den[0]
        dmat[0, j] = num[0]
        bmat[:, j] = num[1:] - a * num[0]
    cmat = np.zeros((1, n))
    cmat[0, 0] = 1.0
    return amat, bmat, cmat, dmat


def _plant_ss(p: ModelParams, amp: bool) -> tuple[np.ndarray, ...]:
    m, k, d, kt = p.mass_kg, p.stiffness_n_per_m, p.damping_n_s_per_m, p.kt_n_per_a
    if amp:
        wa = 2 * math.pi * p.amp_bandwidth_hz
        a = np.array([[0, 1, 0], [-k / m, -d / m, kt / m], [0, 0, -wa]], float)
        b = np.array([[0], [0], [wa]], float)
        c = np.array([[1, 0, 0], [k, d, 0]], float)
    else:
        a = np.array([[0, 1], [-k / m, -d / m]], float)
        b = np.array([[0], [kt / m]], float)
        c = np.array([[1, 0], [k, d]], float)
    return a, b, c, np.zeros((2, 1))


def blocks(p: ModelParams, kind: str, amp: bool = True) -> dict[str, control.StateSpace]:
    """The named blocks of the module docstring, continuous or sampled."""
    import control as ct

    ts = p.period_s
    sampled = kind == SAMPLED
    if kind not in (CONTINUOUS, SAMPLED):
        raise ValueError(f"kind must be {CONTINUOUS!r} or {SAMPLED!r}, got {kind!r}")
    dt: float | bool = ts if sampled else 0
    out: dict[str, ct.StateSpace] = {}

    plant = ct.ss(*_plant_ss(p, amp or sampled), inputs=["i_ref"], outputs=["x", "F"],
                  name="plant")
    if sampled:
        # the plant always has its amplifier here: the HIL plant has it too
        plant = ct.c2d(plant, ts, method="zoh", inputs=["i_ref"], outputs=["x", "F"],
                       name="plant")
        out["delay"] = ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], ts,
                             inputs=["i_ref"], outputs=["i_prev"], name="delay")
    else:
        out["delay"] = ct.ss([], [], [], [[1.0]], inputs=["i_ref"], outputs=["i_prev"],
                             name="delay")
    out["plant"] = plant

    for name, g, kt_n, m_n in (("dob", p.g_dob, p.kt_dob, p.mass_dob),
                               ("rfob", p.g_rfob, p.kt_rfob, p.mass_rfob)):
        if sampled:
            b_lp, a = q_lowpass_z(g, ts)
            b_acc, _ = q_accel_z(g, ts)
        else:
            a = np.array([1.0, 2 * g, g * g])
            b_lp, b_acc = np.array([g * g]), np.array([g * g, 0.0, 0.0])
        sfx = name[0] if name == "dob" else "r"
        # two outputs: the thrust and inertial terms, so L2 and L3 can cut one of them
        th = _observable([kt_n * b_lp], a)
        ac = _observable([m_n * b_acc], a)
        out[f"{name}_i"] = ct.ss(*th, dt, inputs=["i_prev"], outputs=[f"thr_{sfx}"],
                                 name=f"{name}_i")
        out[f"{name}_x"] = ct.ss(*ac, dt, inputs=["x"], outputs=[f"acc_{sfx}"],
                                 name=f"{name}_x")

    if p.lead:
        assert p.lead_gain is not None and p.lead_corner is not None
        if sampled:
            bl, al = lead_z(p.lead_gain, p.lead_corner, ts)
        else:
            bl, al = np.array([p.lead_gain, p.lead_corner]), np.array([1.0, p.lead_corner])
        la, lb, lc, ld = _observable([bl, -bl], al)
        out["lead"] = ct.ss(la, lb, lc, ld, dt, inputs=["thr_r", "acc_r"], outputs=["F_hat"],
                            name="lead")
    else:
        out["lead"] = ct.ss([], [], [], [[1.0, -1.0]], dt, inputs=["thr_r", "acc_r"],
                            outputs=["F_hat"], name="lead")

    g1 = p.mass_dob * p.cf / p.kt_dob
    out["ctrl"] = ct.ss([], [], [], [[g1, -g1, 1.0 / p.kt_dob, -1.0 / p.kt_dob]], dt,
                        inputs=["F_cmd", "F_hat", "thr_d", "acc_d"], outputs=["i_ref"],
                        name="ctrl")
    return out


def _wire(bl: dict[str, control.StateSpace], rename: dict[str, tuple[str, str]],
          inplist: list[str], outlist: list[str]) -> control.StateSpace:
    """Interconnect by signal names; ``rename`` = {block: (old input, new input)} cuts a wire."""
    import control as ct

    syslist = []
    for name, sys in bl.items():
        if name in rename:
            old, new = rename[name]
            labels = [new if s == old else s for s in sys.input_labels]
            sys = ct.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, inputs=labels,
                        outputs=sys.output_labels, name=name)
        syslist.append(sys)
    return ct.interconnect(syslist, inplist=inplist, outlist=outlist, check_unused=False)


def closed_loop(p: ModelParams, kind: str, amp: bool = True) -> control.StateSpace:
    """F_cmd -> (F, x, i_ref, F_hat)."""
    return _wire(blocks(p, kind, amp), {}, ["F_cmd"], ["F", "x", "i_ref", "F_hat"])


def open_loop(p: ModelParams, kind: str, loop: str, amp: bool = True) -> control.StateSpace:
    """The paper's loop transfer function, sign chosen so the characteristic is 1 + L.

    L1 (eq. 14) cuts F_hat at the controller; L2 (eq. 17) the RFOB's thrust term Ktn Q i
    (the inertial term stays in the inner loop); L3 (eq. 19) the RFOB's inertial term
    Mn Q s^2 x. The lead, when on, lies inside each of them.
    """
    bl = blocks(p, kind, amp)
    if loop == "L1":
        # F_hat enters the controller with a minus sign: the loop gain is -(F_hat/F_hat_in)
        sys = _wire(bl, {"ctrl": ("F_hat", "F_hat_in")}, ["F_hat_in"], ["F_hat"])
    elif loop == "L2":
        sys = _wire(bl, {"lead": ("thr_r", "thr_r_in")}, ["thr_r_in"], ["thr_r"])
    elif loop == "L3":
        sys = _wire(bl, {"lead": ("acc_r", "acc_r_in")}, ["acc_r_in"], ["acc_r"])
    else:
        raise ValueError(f"loop must be one of {LOOPS}, got {loop!r}")
    # L2 and L3 close with a plus sign in signal terms (u = y), L1 through the controller's
    # minus: in every case the closed loop is stable iff 1 + L has no unstable zeros
    return -sys
