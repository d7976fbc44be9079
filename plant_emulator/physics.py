"""Plant physics: motor, current amplifier, elastic object, encoder.

The linear part is discretized exactly over one tick with the amplifier's command held
(zero-order hold), using the matrix exponential of an augmented system. The elastic
object is a massless Kelvin-Voigt surface (spring K, damper D) that pushes and never
pulls: in contact its deflection follows the motor; when the contact force would turn
negative the surface lets go and relaxes on its own (dy/dt = -K/D y) until the motor
reaches it again. Mode changes inside a tick are located by bisection on the exact
solution, so entering or leaving contact neither injects nor removes energy beyond
what the physics does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from plant_emulator.errors import PlantError

# augmented state: x, v, i, y (surface deflection), u (held command), 1 (affine terms)
_NX = 6
_X, _V, _I, _Y, _U, _ONE = range(_NX)


@dataclass
class PlantParams:
    mass_kg: float = 1.0
    kt_n_per_a: float = 15.0
    amp_bandwidth_hz: float = 5000.0
    amp_current_limit_a: float = 10.0
    env_stiffness_n_per_m: float = 400.0
    env_damping_n_s_per_m: float = 10.8
    contact_pos_m: float = 0.0
    initial_pos_m: float = 0.0
    encoder_resolution_m: float = 1.0e-9
    stroke_min_m: float = -0.5
    stroke_max_m: float = 0.5

    def validate(self) -> list[tuple[str, str]]:
        """Return (key, problem) pairs; empty when the parameters make a plant."""
        bad: list[tuple[str, str]] = []

        def positive(key: str) -> None:
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                bad.append((key, f"must be a finite number > 0, got {v!r}"))

        def nonneg(key: str) -> None:
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                bad.append((key, f"must be a finite number >= 0, got {v!r}"))

        for key in ("mass_kg", "kt_n_per_a", "amp_bandwidth_hz", "amp_current_limit_a",
                    "encoder_resolution_m"):
            positive(key)
        for key in ("env_stiffness_n_per_m", "env_damping_n_s_per_m"):
            nonneg(key)
        for key in ("contact_pos_m", "initial_pos_m", "stroke_min_m", "stroke_max_m"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                bad.append((key, f"must be a finite number, got {v!r}"))
        if not bad and self.stroke_min_m >= self.stroke_max_m:
            bad.append(("stroke_max_m", "must be greater than stroke_min_m"))
        if not bad and not self.stroke_min_m <= self.initial_pos_m <= self.stroke_max_m:
            bad.append(("initial_pos_m", "must lie within the stroke"))
        return bad


@dataclass
class PlantState:
    pos_m: float = 0.0
    vel_m_per_s: float = 0.0
    current_a: float = 0.0
    deflection_m: float = 0.0  # surface deflection; equals pos - contact_pos in contact
    in_contact: bool = False


@dataclass
class _Mode:
    phi: list[list[float]]  # first 4 rows of expm(A T), as Python floats for speed
    a: np.ndarray


@dataclass
class Plant:
    params: PlantParams
    period_s: float
    state: PlantState = field(default_factory=PlantState)
    mode_switches: int = 0
    stroke_violation: bool = False
    stroke_hit: str = ""  # "stroke_min_m"/"stroke_max_m" on the tick it hit; the loop clears it
    stroke_hits: int = 0
    saturated_ticks: int = 0  # ticks the amplifier clamped the command to its limit
    _at_stop: bool = False

    def __post_init__(self) -> None:
        bad = self.params.validate()
        if bad:
            key, problem = bad[0]
            raise PlantError(f"plant.{key}: {problem}")
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise PlantError(f"period_s must be > 0, got {self.period_s!r}")
        self.state = PlantState(pos_m=self.params.initial_pos_m)
        d = self.params.initial_pos_m - self.params.contact_pos_m
        self.state.in_contact = d >= 0.0
        self.state.deflection_m = max(d, 0.0)
        self._build()

    # -- model ---------------------------------------------------------------------
    def _a_matrix(self, contact: bool) -> np.ndarray:
        p = self.params
        a = np.zeros((_NX, _NX))
        wa = 2.0 * math.pi * p.amp_bandwidth_hz
        a[_X, _V] = 1.0
        a[_V, _I] = p.kt_n_per_a / p.mass_kg
        a[_I, _I] = -wa
        a[_I, _U] = wa
        if contact:
            k, c, m = p.env_stiffness_n_per_m, p.env_damping_n_s_per_m, p.mass_kg
            a[_V, _X] = -k / m
            a[_V, _V] = -c / m
            a[_V, _ONE] = k * p.contact_pos_m / m
            a[_Y, _V] = 1.0  # the deflection follows the motor
        elif p.env_damping_n_s_per_m > 0:
            a[_Y, _Y] = -p.env_stiffness_n_per_m / p.env_damping_n_s_per_m
        return a

    def _build(self) -> None:
        self._modes = {}
        for contact in (False, True):
            a = self._a_matrix(contact)
            phi = expm(a * self.period_s)
            self._modes[contact] = _Mode(phi=[list(map(float, r)) for r in phi[:4]], a=a)

    def set_mass(self, mass_kg: float) -> None:
        if not (math.isfinite(mass_kg) and mass_kg > 0):
            raise PlantError(f"mass change: mass_kg must be > 0, got {mass_kg!r}")
        self.params.mass_kg = mass_kg
        self._build()

    def set_stiffness(self, stiffness_n_per_m: float) -> None:
        if not (math.isfinite(stiffness_n_per_m) and stiffness_n_per_m >= 0):
            raise PlantError(f"stiffness change: must be >= 0, got {stiffness_n_per_m!r}")
        self.params.env_stiffness_n_per_m = stiffness_n_per_m
        self._build()

    # -- observables ---------------------------------------------------------------
    def contact_force_n(self) -> float:
        """True reaction force of the object on the motor (>= 0)."""
        s, p = self.state, self.params
        if not s.in_contact:
            return 0.0
        return max(0.0, p.env_stiffness_n_per_m * s.deflection_m
                   + p.env_damping_n_s_per_m * s.vel_m_per_s)

    def encoder_pos_m(self) -> float:
        r = self.params.encoder_resolution_m
        return round(self.state.pos_m / r) * r

    def clamp_command(self, i_cmd_a: float) -> float:
        lim = self.params.amp_current_limit_a
        return min(max(i_cmd_a, -lim), lim)

    # -- stepping --------------------------------------------------------------------
    def step(self, i_cmd_a: float) -> None:
        """Advance one tick with the amplifier command ``i_cmd_a`` held."""
        u = self.clamp_command(i_cmd_a)
        if u != i_cmd_a:
            self.saturated_ticks += 1
        s = self.state
        z = (s.pos_m, s.vel_m_per_s, s.current_a, s.deflection_m, u, 1.0)
        nxt = _apply(self._modes[s.in_contact].phi, z)
        if self._mode_holds(s.in_contact, nxt):
            self._store(nxt, s.in_contact)
        else:
            self._step_with_events(z, self.period_s)
        if not self.params.stroke_min_m <= s.pos_m <= self.params.stroke_max_m:
            self._hard_stop()
        elif self._at_stop:
            self._at_stop = False

    def _hard_stop(self) -> None:
        """A stroke end is a rigid stop: the motor stays at it and its velocity is lost (a
        fully inelastic impact: the model has no stop stiffness)."""
        s, p = self.state, self.params
        self.stroke_violation = True
        if not self._at_stop:  # one event per impact, not per tick pressed against it
            self._at_stop = True
            self.stroke_hits += 1
            self.stroke_hit = "stroke_max_m" if s.pos_m > p.stroke_max_m else "stroke_min_m"
        s.pos_m = min(max(s.pos_m, p.stroke_min_m), p.stroke_max_m)
        s.vel_m_per_s = 0.0
        if s.in_contact:
            s.deflection_m = s.pos_m - p.contact_pos_m

    def _store(self, z: tuple[float, ...] | list[float], contact: bool) -> None:
        s = self.state
        s.pos_m, s.vel_m_per_s, s.current_a = z[_X], z[_V], z[_I]
        s.deflection_m = (z[_X] - self.params.contact_pos_m) if contact else z[_Y]
        s.in_contact = contact

    def _mode_holds(self, contact: bool, z: tuple[float, ...] | list[float]) -> bool:
        return self._guard(contact, z) >= 0.0

    def _guard(self, contact: bool, z: tuple[float, ...] | list[float]) -> float:
        """>= 0 while the mode is valid; crosses zero at the mode change."""
        p = self.params
        if contact:
            # the surface lets go when it would have to pull
            y = z[_X] - p.contact_pos_m
            return p.env_stiffness_n_per_m * y + p.env_damping_n_s_per_m * z[_V] + 1e-15
        # the motor reaches the (relaxing) surface
        return z[_Y] - (z[_X] - p.contact_pos_m) + 1e-15

    def _step_with_events(self, z0: tuple[float, ...], dt: float) -> None:
        contact = self.state.in_contact
        z = np.array(z0)
        remaining = dt
        for _ in range(8):  # more switches than this within one tick is not physical
            a = self._modes[contact].a
            end = expm(a * remaining) @ z
            if self._mode_holds(contact, end):
                z = end
                break
            lo, hi = 0.0, remaining
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if self._mode_holds(contact, expm(a * mid) @ z):
                    lo = mid
                else:
                    hi = mid
            z = expm(a * hi) @ z
            remaining -= hi
            contact = not contact
            self.mode_switches += 1
            if contact:
                z[_Y] = z[_X] - self.params.contact_pos_m
            elif self.params.env_damping_n_s_per_m == 0:
                z[_Y] = 0.0  # a massless undamped surface springs back at once
            if remaining <= 0.0:
                break
        self._store(list(map(float, z)), contact)


def _apply(phi: list[list[float]], z: tuple[float, ...]) -> list[float]:
    return [r[0] * z[0] + r[1] * z[1] + r[2] * z[2] + r[3] * z[3] + r[4] * z[4] + r[5] * z[5]
            for r in phi]
