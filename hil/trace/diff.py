"""`diff`: the signals of two traces on a common time base.

B is interpolated onto A's times within the overlap of the two; per signal of
/plant/truth and /drive/telemetry the max and RMS of |A - B| are compared with an
absolute tolerance. Lockstep runs are deterministic (virtual time), so the default
tolerances are tight: they allow the float32 arithmetic of another drive build or
machine, not a different behaviour. exec_time_us is wall-clock work time and is only
reported (tolerance inf) unless a tolerance is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.errors import HilError
from hil.textfmt import table
from hil.trace.errors import TraceError
from hil.trace.fields import SIGNAL_TOPICS, series
from hil.trace.model import Trace

DEFAULT_TOLERANCES: dict[str, float] = {
    "pos_m": 1e-6,
    "enc_pos_m": 1e-6,
    "vel_m_per_s": 1e-4,
    "current_a": 1e-3,
    "i_ref_a": 1e-3,
    "force_true_n": 1e-3,
    "force_cmd_n": 1e-6,
    "mass_kg": 1e-9,
    "in_contact": 0.0,
    "force_hat_n": 1e-3,
    "dist_hat_n": 1e-3,
    "acc_ref_m_per_s2": 1e-2,
    "exec_time_us": math.inf,
}
NOT_SIGNALS = ("tick", "t_s")


@dataclass
class DiffRow:
    signal: str
    n: int
    max_abs: float
    rms: float
    tol: float

    @property
    def ok(self) -> bool:
        return self.max_abs <= self.tol or (math.isnan(self.max_abs) and self.n == 0)


def parse_tolerances(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        name, sep, value = it.partition("=")
        try:
            tol = float(value)
        except ValueError:
            tol = -1.0
        if not sep or not name or not tol >= 0:
            raise HilError(f"--tol {it}: expected SIGNAL=ABS with ABS >= 0, "
                           "e.g. --tol force_true_n=1e-3")
        out[name] = tol
    return out


def _fields(trace: Trace, topic: str) -> list[str]:
    return [k for k, v in trace.records_head(topic).items()
            if k not in NOT_SIGNALS and isinstance(v, (int, float))]


def diff(a: Trace, b: Trace, tol: dict[str, float]) -> list[DiffRow]:
    rows = []
    for topic in SIGNAL_TOPICS:
        fa, fb = _fields(a, topic), set(_fields(b, topic))
        for field in fa:
            if field not in fb:
                continue
            ta, va = series(a, topic, field)
            tb, vb = series(b, topic, field)
            lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
            m = (ta >= lo - 1e-12) & (ta <= hi + 1e-12)
            if not np.any(m):
                raise TraceError(b.path, f"{topic}: no time in common with {a.path} "
                                 f"([{ta[0]:g}, {ta[-1]:g}] s vs [{tb[0]:g}, {tb[-1]:g}] s)")
            d = np.abs(va[m] - np.interp(ta[m], tb, vb))
            limit = tol.get(field, DEFAULT_TOLERANCES.get(field, 0.0))
            rows.append(DiffRow(field, int(m.sum()), float(np.max(d)),
                                float(np.sqrt(np.mean(d ** 2))), limit))
    unknown = set(tol) - {r.signal for r in rows}
    if unknown:
        raise HilError(f"--tol: no such signal in both traces: {', '.join(sorted(unknown))}")
    if not rows:
        raise TraceError(a.path, f"no signals of {' or '.join(SIGNAL_TOPICS)} in both traces")
    return rows


def diff_table(rows: list[DiffRow]) -> str:
    t = [["signal", "samples", "max |A-B|", "RMS", "tolerance", "verdict"]]
    for r in rows:
        t.append([r.signal, str(r.n), f"{r.max_abs:.3g}", f"{r.rms:.3g}", f"{r.tol:g}",
                  "ok" if r.ok else "OUTSIDE"])
    return table(t)
