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


@dataclass(slots=True)  # slots: the tick loop reads and writes these every tick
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
        p = self.params
        self._lim = p.amp_current_limit_a
        self._k, self._d, self._c = (p.env_stiffness_n_per_m, p.env_damping_n_s_per_m,
                                     p.contact_pos_m)
        self._stroke = (p.stroke_min_m, p.stroke_max_m)
        self._enc_r = p.encoder_resolution_m
        self._fast = _fast_coefficients(self._modes[False].phi, self._modes[True].phi)
        self._block_parts = None if self._fast is None else (
            *self._fast, (self._k, self._d, self._c, self._lim, self._enc_r, *self._stroke))

    def block_parts(self) -> tuple[tuple[float, ...], tuple[float, ...],
                                   tuple[float, ...]] | None:
        """What a compiled tick loop needs to step this plant as step() does (free and
        contact coefficients; stiffness, damping, contact position, current limit,
        encoder resolution, stroke ends), the same object until the plant is rebuilt;
        None while only step() may step it (no fast path, or pressed against a stop)."""
        return None if self._at_stop else self._block_parts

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
        s = self.state
        if not s.in_contact:
            return 0.0
        f = self._k * s.deflection_m + self._d * s.vel_m_per_s
        return f if f > 0.0 else 0.0

    def encoder_pos_m(self) -> float:
        r = self._enc_r
        return round(self.state.pos_m / r) * r

    def clamp_command(self, i_cmd_a: float) -> float:
        lim = self.params.amp_current_limit_a
        return min(max(i_cmd_a, -lim), lim)

    # -- stepping --------------------------------------------------------------------
    def step(self, i_cmd_a: float) -> float:
        """Advance one tick with the amplifier command ``i_cmd_a`` held; return the
        contact force after it (what contact_force_n() says, at no extra cost)."""
        # Runs once per lockstep tick, so in plain floats with the mode's nonzero
        # coefficients only (the same products and sums as _apply, minus exact zeros);
        # the mode-change search runs only when the guard trips.
        lim = self._lim
        if i_cmd_a > lim:
            u = lim
            self.saturated_ticks += 1
        elif i_cmd_a < -lim:
            u = -lim
            self.saturated_ticks += 1
        else:
            u = i_cmd_a
        s = self.state
        fast = self._fast
        f = 0.0
        if fast is None:
            self._step_general(u)
            f = self.contact_force_n()
        else:
            x, v, i = s.pos_m, s.vel_m_per_s, s.current_a
            c = self._c
            if s.in_contact:
                (x0, x1, x2, x4, x5, v0, v1, v2, v4, v5, i2, i4) = fast[1]
                xn = x0 * x + x1 * v + x2 * i + x4 * u + x5
                vn = v0 * x + v1 * v + v2 * i + v4 * u + v5
                g = self._k * (xn - c) + self._d * vn  # the contact force, if it holds
                if g + 1e-15 >= 0.0:
                    s.pos_m, s.vel_m_per_s, s.current_a = xn, vn, i2 * i + i4 * u
                    s.deflection_m = xn - c
                    f = g if g > 0.0 else 0.0
                else:
                    self._step_with_events((x, v, i, s.deflection_m, u, 1.0), self.period_s)
                    f = self.contact_force_n()
            else:
                (x0, x1, x2, x4, v1, v2, v4, i2, i4, y3) = fast[0]
                xn = x0 * x + x1 * v + x2 * i + x4 * u
                yn = y3 * s.deflection_m
                if yn - (xn - c) + 1e-15 >= 0.0:
                    s.pos_m, s.vel_m_per_s = xn, v1 * v + v2 * i + v4 * u
                    s.current_a, s.deflection_m = i2 * i + i4 * u, yn
                else:
                    self._step_with_events((x, v, i, s.deflection_m, u, 1.0), self.period_s)
                    f = self.contact_force_n()
        lo, hi = self._stroke
        if not lo <= s.pos_m <= hi:
            self._hard_stop()
            return self.contact_force_n()
        if self._at_stop:
            self._at_stop = False
        return f

    def _step_general(self, u: float) -> None:
        s = self.state
        z = (s.pos_m, s.vel_m_per_s, s.current_a, s.deflection_m, u, 1.0)
        nxt = _apply(self._modes[s.in_contact].phi, z)
        if self._mode_holds(s.in_contact, nxt):
            self._store(nxt, s.in_contact)
        else:
            self._step_with_events(z, self.period_s)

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


# Coefficients of phi that the model makes zero, per mode (row, column): in free motion
# the surface relaxes on its own and nothing is affine; in contact the deflection is
# x - contact_pos (row Y unused). The current row never depends on x, v, y or 1.
_FREE_ZEROS = [(_X, _Y), (_X, _ONE), (_V, _X), (_V, _Y), (_V, _ONE), (_I, _X), (_I, _V),
               (_I, _Y), (_I, _ONE), (_Y, _X), (_Y, _V), (_Y, _I), (_Y, _U), (_Y, _ONE)]
_CONTACT_ZEROS = [(_X, _Y), (_V, _Y), (_I, _X), (_I, _V), (_I, _Y), (_I, _ONE)]


def _fast_coefficients(free: list[list[float]], contact: list[list[float]]
                       ) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """The nonzero coefficients the fast step uses; None (the general step) unless the
    model's zeros are exactly 0.0 in phi, so that leaving them out changes no result."""
    if any(free[r][c] != 0.0 for r, c in _FREE_ZEROS) or any(
            contact[r][c] != 0.0 for r, c in _CONTACT_ZEROS):
        return None
    f, k = free, contact
    return ((f[_X][_X], f[_X][_V], f[_X][_I], f[_X][_U], f[_V][_V], f[_V][_I], f[_V][_U],
             f[_I][_I], f[_I][_U], f[_Y][_Y]),
            (k[_X][_X], k[_X][_V], k[_X][_I], k[_X][_U], k[_X][_ONE],
             k[_V][_X], k[_V][_V], k[_V][_I], k[_V][_U], k[_V][_ONE], k[_I][_I], k[_I][_U]))
