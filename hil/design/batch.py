"""The sampled-data model of hil.analysis.model, vectorized over many parameter sets.

The same blocks and the same wiring as ``hil.analysis.model`` (ZOH plant with the
amplifier, one-tick current delay, Tustin Q filters and lead as the firmware computes
them, realized in the observable form), but assembled with numpy for N parameter sets
at once: the closed-loop state matrix (N, n, n) for the exact poles, the loop transfer
functions L1-L3 and F_res/F_cmd evaluated on z = e^{jwTs} from the blocks' own rational
functions, and the step response on a decimated tick grid from powers of the closed-loop
matrix. A design search needs thousands of such evaluations; python-control's
interconnect costs seconds for one. ``tests/hil/test_design.py`` checks every figure
here against hil.analysis for the same parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import scipy.linalg

from hil.analysis.model import ModelParams, lead_z, q_accel_z, q_lowpass_z

# ModelParams' numeric fields, in order; lead_gain/lead_corner NaN means no lead
PARAM_FIELDS = tuple(f.name for f in fields(ModelParams))


@dataclass
class Batch:
    """N parameter sets as arrays (one per ModelParams field); one Ts and one lead on/off."""

    values: dict[str, np.ndarray]

    @classmethod
    def of(cls, params: list[ModelParams]) -> Batch:
        if not params:
            raise ValueError("an empty batch")
        vals = {}
        for name in PARAM_FIELDS:
            col = [getattr(p, name) for p in params]
            vals[name] = np.array([math.nan if v is None else float(v) for v in col])
        return cls(vals)

    @classmethod
    def from_arrays(cls, base: ModelParams, **arrays: Any) -> Batch:
        """``base`` with some fields replaced by arrays (broadcast to one length)."""
        n = max([np.size(a) for a in arrays.values()] or [1])
        vals = {}
        for name in PARAM_FIELDS:
            v = arrays.get(name, getattr(base, name))
            v = math.nan if v is None else v
            vals[name] = np.broadcast_to(np.asarray(v, float), (n,)).astype(float)
        return cls(vals)

    def __len__(self) -> int:
        return len(self.values["mass_kg"])

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["values"][name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def lead(self) -> bool:
        on = np.isfinite(self.values["lead_gain"]) & np.isfinite(self.values["lead_corner"])
        if on.any() != on.all():
            raise ValueError("a batch has the lead on for all its sets or for none")
        return bool(on.all())

    @property
    def ts(self) -> float:
        ts = self.values["period_s"]
        if np.ptp(ts) > 0:
            raise ValueError("a batch has one period_s")
        return float(ts[0])

    def params(self, i: int) -> ModelParams:
        kw: dict[str, Any] = {k: float(v[i]) for k, v in self.values.items()}
        for k in ("lead_gain", "lead_corner"):
            if not math.isfinite(kw[k]):
                kw[k] = None
        return ModelParams(**kw)


_ZOH_CACHE: dict[tuple[float, ...], tuple[np.ndarray, np.ndarray]] = {}


def _plant_zoh(b: Batch) -> tuple[np.ndarray, np.ndarray]:
    """(Ad (N,3,3), Bd (N,3)): the plant with its first-order amplifier, ZOH over Ts.

    A design search sees the same few plants with many controllers: each distinct plant
    is discretized once (scipy's expm costs milliseconds a matrix)."""
    ts = b.ts
    keys = np.stack([b.mass_kg, b.stiffness_n_per_m, b.damping_n_s_per_m, b.kt_n_per_a,
                     b.amp_bandwidth_hz], axis=1)
    uniq, inv = np.unique(keys, axis=0, return_inverse=True)
    ad = np.empty((len(uniq), 3, 3))
    bd = np.empty((len(uniq), 3))
    todo = []
    for i, row in enumerate(uniq):
        hit = _ZOH_CACHE.get((*row.tolist(), ts))
        if hit is None:
            todo.append(i)
        else:
            ad[i], bd[i] = hit
    if todo:
        m, k, d, kt, amp = (uniq[todo, j] for j in range(5))
        wa = 2 * np.pi * amp
        aug = np.zeros((len(todo), 4, 4))
        aug[:, 0, 1] = 1.0
        aug[:, 1, 0], aug[:, 1, 1], aug[:, 1, 2] = -k / m, -d / m, kt / m
        aug[:, 2, 2], aug[:, 2, 3] = -wa, wa
        e = scipy.linalg.expm(aug * ts)
        if len(_ZOH_CACHE) > 100_000:
            _ZOH_CACHE.clear()
        for j, i in enumerate(todo):
            ad[i], bd[i] = e[j, :3, :3], e[j, :3, 3]
            _ZOH_CACHE[(*uniq[i].tolist(), ts)] = (ad[i].copy(), bd[i].copy())
    inv = inv.reshape(-1)
    return ad[inv], bd[inv]


def _filters(b: Batch) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per set: numerators (N,3) and denominators (N,3) in powers of z^-1, with the gains
    Ktn and Mn in the numerators, as the firmware's biquads; the lead (N,2) likewise."""
    ts = b.ts
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, g, kt_n, m_n in (("dob", b.g_dob, b.kt_dob, b.mass_dob),
                               ("rfob", b.g_rfob, b.kt_rfob, b.mass_rfob)):
        lp = [q_lowpass_z(float(x), ts) for x in g]
        ac = [q_accel_z(float(x), ts) for x in g]
        den = np.array([a for _, a in lp])
        out[f"{name}_i"] = (np.array([bb for bb, _ in lp]) * kt_n[:, None], den)
        out[f"{name}_x"] = (np.array([bb for bb, _ in ac]) * m_n[:, None], den)
    if b.lead:
        ll = [lead_z(float(a), float(w), ts) for a, w in zip(b.lead_gain, b.lead_corner,
                                                              strict=True)]
        out["lead"] = (np.array([bb for bb, _ in ll]), np.array([a for _, a in ll]))
    return out


# state layout of the closed loop: plant x, v, i | delay | four biquads | lead
P, DL, DI, DX, RI, RX, LD = 0, 3, 4, 6, 8, 10, 12


def closed_loop_matrices(b: Batch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A (N,n,n), B (N,n) for F_cmd, C (N,n) for F_res): X_{k+1} = A X_k + B F_cmd."""
    n_b = len(b)
    ns = 13 if b.lead else 12
    ad, bd = _plant_zoh(b)
    f = _filters(b)
    g1 = b.mass_dob * b.cf / b.kt_dob
    z = np.zeros((n_b, ns))

    def e(i: int) -> np.ndarray:
        r = z.copy()
        r[:, i] = 1.0
        return r

    x_row = e(P)
    d_row = e(DL)

    def biquad_out(key: str, s0: int, in_row: np.ndarray) -> np.ndarray:
        num, _ = f[key]
        return e(s0) + num[:, :1] * in_row

    thr_d = biquad_out("dob_i", DI, d_row)
    acc_d = biquad_out("dob_x", DX, x_row)
    thr_r = biquad_out("rfob_i", RI, d_row)
    acc_r = biquad_out("rfob_x", RX, x_row)
    diff = thr_r - acc_r
    if b.lead:
        bl, _ = f["lead"]
        fhat = e(LD) + bl[:, :1] * diff
    else:
        fhat = diff
    u_row = -g1[:, None] * fhat + (thr_d - acc_d) / b.kt_dob[:, None]
    u_r = g1

    a = np.zeros((n_b, ns, ns))
    bvec = np.zeros((n_b, ns))
    a[:, P:P + 3, P:P + 3] = ad
    a[:, P:P + 3, :] += bd[:, :, None] * u_row[:, None, :]
    bvec[:, P:P + 3] = bd * u_r[:, None]
    a[:, DL, :] = u_row
    bvec[:, DL] = u_r
    for key, s0, in_row in (("dob_i", DI, d_row), ("dob_x", DX, x_row),
                            ("rfob_i", RI, d_row), ("rfob_x", RX, x_row)):
        num, den = f[key]
        a1, a2 = den[:, 1], den[:, 2]
        # observable form: s1' = -a1 s1 + s2 + (b1 - a1 b0) in, s2' = -a2 s1 + (b2 - a2 b0) in
        a[:, s0, s0], a[:, s0, s0 + 1], a[:, s0 + 1, s0] = -a1, 1.0, -a2
        a[:, s0, :] += (num[:, 1] - a1 * num[:, 0])[:, None] * in_row
        a[:, s0 + 1, :] += (num[:, 2] - a2 * num[:, 0])[:, None] * in_row
    if b.lead:
        bl, al = f["lead"]
        a[:, LD, LD] = -al[:, 1]
        a[:, LD, :] += (bl[:, 1] - al[:, 1] * bl[:, 0])[:, None] * diff
    c = np.zeros((n_b, ns))
    c[:, P], c[:, P + 1] = b.stiffness_n_per_m, b.damping_n_s_per_m
    return a, bvec, c


def poles(b: Batch) -> np.ndarray:
    """Closed-loop z-plane poles (N, n)."""
    a, _, _ = closed_loop_matrices(b)
    return np.linalg.eigvals(a)


def max_pole_radius(b: Batch) -> np.ndarray:
    return np.max(np.abs(poles(b)), axis=1)


# -- frequency responses -------------------------------------------------------------------

def _poly_z(coef: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """sum_k coef[:, k] z^-k at zi = z^-1 (N, W)."""
    out = np.zeros((coef.shape[0], zi.shape[-1]), complex)
    p = np.ones_like(zi)
    for k in range(coef.shape[1]):
        out += coef[:, k:k + 1] * p
        p = p * zi
    return out


def _plant_x_f(b: Batch, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Px = x/i_ref and Pf = F/i_ref of the ZOH plant at z (W,): C adj(zI - A) B / det,
    with adj(zI - A) = z^2 I + z (A + c1 I) + A^2 + c1 A + c2 I (Cayley-Hamilton, 3x3)."""
    ad, bd = _plant_zoh(b)
    tr = np.trace(ad, axis1=1, axis2=2)
    a2 = ad @ ad
    c1 = -tr
    c2 = 0.5 * (tr ** 2 - np.trace(a2, axis1=1, axis2=2))
    c3 = -np.linalg.det(ad)
    eye = np.eye(3)[None]
    m1 = ad + c1[:, None, None] * eye
    m0 = a2 + c1[:, None, None] * ad + c2[:, None, None] * eye
    zz = z[None, :]
    den = zz ** 3 + c1[:, None] * zz ** 2 + c2[:, None] * zz + c3[:, None]
    cx = np.zeros((len(b), 3))
    cx[:, 0] = 1.0
    cf = np.zeros((len(b), 3))
    cf[:, 0], cf[:, 1] = b.stiffness_n_per_m, b.damping_n_s_per_m
    out = []
    for c in (cx, cf):
        n2 = np.einsum("ni,ni->n", c, bd)
        n1 = np.einsum("ni,nij,nj->n", c, m1, bd)
        n0 = np.einsum("ni,nij,nj->n", c, m0, bd)
        out.append((n2[:, None] * zz ** 2 + n1[:, None] * zz + n0[:, None]) / den)
    return out[0], out[1]


LOOP_NAMES = ("L1", "L2", "L3", "T")


def responses(b: Batch, w: np.ndarray) -> dict[str, np.ndarray]:
    """L1 (eq. 14), L2 (eq. 17), L3 (eq. 19) with the sign of hil.analysis.model.open_loop
    (characteristic 1 + L), and T = F_res/F_cmd, at w rad/s: arrays (N, W)."""
    ts = b.ts
    z = np.exp(1j * w * ts)
    zi = (1.0 / z)[None, :]
    f = _filters(b)
    px, pf = _plant_x_f(b, z)
    q = {k: _poly_z(num, zi) / _poly_z(den, zi) for k, (num, den) in f.items()
         if k != "lead"}
    lead = _poly_z(f["lead"][0], zi) / _poly_z(f["lead"][1], zi) if b.lead else 1.0
    g1 = (b.mass_dob * b.cf / b.kt_dob)[:, None]
    kd = b.kt_dob[:, None]
    # i_ref (1 - Qd_i z^-1 / Ktn + Qd_x Px / Ktn) = g1 (F_cmd - F_hat): the DOB loop
    dd = 1.0 - q["dob_i"] * zi / kd + q["dob_x"] * px / kd
    thr = q["rfob_i"] * zi    # F_hat's thrust term per unit i_ref (Ktn_rfob inside)
    acc = q["rfob_x"] * px    # its inertial term (Mn_rfob inside)
    gl = g1 * lead
    return {
        "L1": gl * (thr - acc) / dd,
        "L2": gl * thr / (dd - gl * acc),
        "L3": -gl * acc / (dd + gl * thr),
        "T": pf * g1 / (dd + gl * (thr - acc)),
    }


def frequency_grid(ts: float, n: int = 3000) -> np.ndarray:
    """As hil.analysis.metrics.frequency_grid: 0.1 rad/s to the Nyquist frequency."""
    return np.logspace(-1, math.log10(math.pi / ts), n)


def phase_margins(h: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row: the phase margin of the gain crossing nearest -1 in phase (the smallest in
    magnitude, as hil.analysis.metrics.loop_margins; degrees in (-180, 180]; inf when |L|
    never crosses 1) and its crossover frequency; crossings located by linear
    interpolation of ln|L| in ln w."""
    lg = np.log(np.maximum(np.abs(h), 1e-300))
    s = np.sign(lg)
    cross = s[:, :-1] != s[:, 1:]
    pm = np.full(h.shape[0], np.inf)
    wc = np.full(h.shape[0], np.nan)
    rows, cols = np.nonzero(cross)
    if len(rows):
        l0, l1 = lg[rows, cols], lg[rows, cols + 1]
        t = l0 / (l0 - l1)
        lw = np.log(w)
        wx = np.exp(lw[cols] + t * (lw[cols + 1] - lw[cols]))
        hx = h[rows, cols] + t * (h[rows, cols + 1] - h[rows, cols])
        m = np.degrees(np.angle(hx)) + 180.0
        m = (m + 180.0) % 360.0 - 180.0
        m = np.where(m == -180.0, 180.0, m)
        order = np.lexsort((np.abs(m), rows))  # per row, the smallest in magnitude first
        first = np.ones(len(order), bool)
        first[1:] = rows[order][1:] != rows[order][:-1]
        sel = order[first]
        pm[rows[sel]] = m[sel]
        wc[rows[sel]] = wx[sel]
    return pm, wc


# -- step responses ---------------------------------------------------------------------

def step_responses(b: Batch, horizon_s: float, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """F_res for a unit F_cmd step on every ``stride``-th tick (N, K): the value at tick k
    is F after the plant held the drive's answer to SENSOR k, as the recorder stores it
    (and hil.analysis.response.step_response returns). Exact at those ticks: powers of A."""
    a, bvec, c = closed_loop_matrices(b)
    am = np.linalg.matrix_power(a, stride)
    # sum_{i < stride} A^i B: what the held step adds over ``stride`` ticks
    bstep = np.zeros_like(bvec)
    v = bvec.copy()
    for _ in range(stride):
        bstep += v
        v = np.einsum("nij,nj->ni", a, v)
    # as many ticks as a run of horizon_s has (hil.analysis.response.step_response too)
    n_out = max(2, round(horizon_s / (b.ts * stride)))
    x = bvec.copy()  # X_1 = B (X_0 = 0): the value stored at tick 0
    # start at X_1, then tick index j*stride -> state X_{j*stride + 1}
    y = np.empty((len(b), n_out))
    for j in range(n_out):
        y[:, j] = np.einsum("ni,ni->n", c, x)
        x = np.einsum("nij,nj->ni", am, x) + bstep
    t = np.arange(n_out) * stride * b.ts
    return t, y


def step_figures(t: np.ndarray, y: np.ndarray, ref: np.ndarray, band_pct: float = 2.0
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(settling time (inf if still outside the band at the end), overshoot %) per row,
    by the rules of hil.analysis.metrics.step_metrics."""
    out = np.abs(y - ref[:, None]) > band_pct / 100 * np.abs(ref[:, None])
    n = y.shape[1]
    last = n - 1 - np.argmax(out[:, ::-1], axis=1)
    any_out = out.any(axis=1)
    settle = np.where(~any_out, 0.0, t[np.minimum(last + 1, n - 1)])
    settle = np.where(any_out & (last == n - 1), np.inf, settle)
    pk = np.where(ref > 0, y.max(axis=1), y.min(axis=1))
    ov = np.maximum(0.0, (pk - ref) / ref * 100)
    return settle, ov


def band_edge_distance(y: np.ndarray, ref: np.ndarray, band_pct: float = 2.0) -> np.ndarray:
    """Per row: how close (in % of the reference) an extremum of the response after its
    first entry into the band comes to the band's edge. Near zero, the settling time is
    ill-conditioned: a hair more overshoot adds a whole half-period to it."""
    e = (y - ref[:, None]) / np.abs(ref[:, None]) * 100
    d = np.diff(e, axis=1)
    ext = np.zeros_like(e, bool)
    ext[:, 1:-1] = (d[:, :-1] * d[:, 1:]) <= 0
    entered = np.maximum.accumulate(np.abs(e) <= band_pct, axis=1)
    dist = np.where(ext & entered, np.abs(np.abs(e) - band_pct), np.inf)
    return dist.min(axis=1)
