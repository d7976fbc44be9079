"""The signals of a run that specs, traces and reports speak of.

Plant truth comes from the plant per tick (never over the bus); drive signals are
decoded from the frames the drive sent. Every signal is a time series on the tick grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.columns import Columns, increasing
from hil.trace.format import TELEMETRY_FIELDS
from plant_emulator.lockstep import TickRecord

# name -> (source, unit, description)
SIGNALS: dict[str, tuple[str, str, str]] = {
    "pos_m": ("plant", "m", "true motor position"),
    "enc_pos_m": ("plant", "m", "encoder position sent in SENSOR"),
    "vel_m_per_s": ("plant", "m/s", "true motor velocity"),
    "current_a": ("plant", "A", "true amplifier output current"),
    "force_true_n": ("plant", "N", "true reaction force of the elastic object"),
    "mass_kg": ("plant", "kg", "true motor mass"),
    "i_ref_a": ("drive", "A", "current reference from ACTUATION"),
    "drive_state": ("drive", "", "drive state from ACTUATION (0 BOOT 1 IDLE 2 ENABLED 3 FAULT)"),
    "force_cmd_n": ("host", "N", "force command sent in COMMAND"),
    "force_hat_n": ("drive", "N", "RFOB estimated reaction force (TELEMETRY_FORCE)"),
    "dist_hat_n": ("drive", "N", "DOB estimated disturbance (TELEMETRY_FORCE)"),
    "acc_ref_m_per_s2": ("drive", "m/s^2", "acceleration reference (TELEMETRY_CTRL)"),
    "exec_time_us": ("drive", "us", "firmware control step time (TELEMETRY_CTRL)"),
    "latency_us": ("rig", "us", "SENSOR sent to ACTUATION received, wall clock (NaN: missed)"),
}


@dataclass
class Series:
    t_s: np.ndarray
    values: np.ndarray
    ordered: bool = False  # t_s strictly increasing: a window is a slice, found by bisection

    def span(self, a: float, b: float, eps: float = 0.0) -> slice | np.ndarray:
        """The samples with a - eps <= t <= b + eps: a slice of an ordered series (no
        mask as long as the run), else a mask."""
        t = self.t_s
        if self.ordered:
            return slice(int(np.searchsorted(t, a - eps, "left")),
                         int(np.searchsorted(t, b + eps, "right")))
        return (t >= a - eps) & (t <= b + eps)

    def window(self, a: float, b: float) -> np.ndarray:
        return self.values[self.span(a, b, 1e-12)]


class RunSignals:
    """Signal name -> Series for one run; ``columns`` in files keeps a long run's series
    out of the process's memory (hil.columns)."""

    def __init__(self, period_s: float, columns: Columns | None = None) -> None:
        self.period_s = period_s
        self.columns = columns or Columns()
        self._s: dict[str, Series] = {}
        self._t: tuple[np.ndarray, np.ndarray, bool] | None = None  # last ticks, their t_s

    def put(self, name: str, ticks: np.ndarray, values: np.ndarray) -> None:
        if self._t is not None and self._t[0] is ticks:  # the signals of one tick grid
            t_s, ordered = self._t[1], self._t[2]
        else:
            ticks_a = np.asarray(ticks)
            t_s = self.columns.fill(len(ticks_a), float, lambda s: np.asarray(
                ticks_a[s], dtype=float) * self.period_s)
            ordered = increasing(t_s)
            self._t = (ticks, t_s, ordered)
        v = np.asarray(values)
        if v.dtype != np.float64:
            v = self.columns.fill(len(v), float, lambda s: np.asarray(v[s], dtype=float))
        self._s[name] = Series(t_s, v, ordered)

    def get(self, name: str) -> Series | None:
        return self._s.get(name)

    def names(self) -> list[str]:
        return list(self._s)


def run_signals(period_s: float, record: TickRecord,
                telemetry: dict[int, dict[str, float]],
                columns: Columns | None = None) -> RunSignals:
    """The signals of a run for the specs: plant truth per tick and drive telemetry."""
    sig = RunSignals(period_s, columns)
    ticks = np.asarray(record.tick)
    for name, (source, _, _) in SIGNALS.items():
        if source in ("plant", "host") or name in ("i_ref_a", "drive_state"):
            col = getattr(record, name)
            if len(col) == len(ticks):  # a loop that does not fill it leaves it out
                sig.put(name, ticks, np.asarray(col, dtype=float)
                        if isinstance(col, list) else col)
    if len(record.latency_ns) == len(ticks):  # the rig's own timing; < 0 marks a miss
        lat_ns = np.asarray(record.latency_ns)

        def lat_us(s: slice) -> np.ndarray:
            lat = np.asarray(lat_ns[s], dtype=float) / 1e3
            return np.where(lat < 0, np.nan, lat)

        sig.put("latency_us", ticks, sig.columns.fill(len(lat_ns), float, lat_us))
    # only ticks whose two telemetry frames both arrived, as in the trace's /drive/telemetry
    full = sorted(k for k, row in telemetry.items() if all(f in row for f in TELEMETRY_FIELDS))
    if full:
        for f in TELEMETRY_FIELDS:
            sig.put(f, np.array(full), np.asarray([telemetry[k][f] for k in full], dtype=float))
    return sig


# Recorders never finished when the interpreter exits (a caller that dropped one): the
