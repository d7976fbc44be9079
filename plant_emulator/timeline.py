"""The scenario timeline as the tick loop runs it: steps, ramps, sines, chirps, conditions.

Each event fires at a time or when a condition on the plant holds (plus a delay). A
profile event (ramp, sine, chirp) then sets its value on every tick until it ends. The
loop asks ``actions(k)`` once per tick; with nothing due that is one comparison.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from collections.abc import Callable
from dataclasses import dataclass, field

from plant_emulator.faults import FaultSpec
from plant_emulator.physics import Plant

# bus faults (plant_emulator.faults): a window of duration_ticks from when they fire
FAULT_KINDS = ("drop", "delay", "duplicate", "reorder", "corrupt", "bus_silence", "babble")

# condition operators of `when = "force_true_n > 0.05"`
OPS: dict[str, Callable[[float, float], bool]] = {
    ">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le,
}
# signals a condition may name, read from the plant at the tick
CONDITION_SIGNALS: dict[str, Callable[[Plant], float]] = {
    "force_true_n": lambda p: p.contact_force_n(),
    "pos_m": lambda p: p.state.pos_m,
    "vel_m_per_s": lambda p: p.state.vel_m_per_s,
    "current_a": lambda p: p.state.current_a,
}


@dataclass
class TimelineEvent:
    kind: str  # enable, disable, clear_fault, force, force_ramp, force_sine, force_chirp,
    #            mass, mass_ramp, stiffness
    value: float = 0.0  # target (step/ramp) or offset (sine/chirp)
    at_tick: int | None = None
    when: str | None = None  # "contact" or "<signal> <op> <number>"
    delay_ticks: int = 0
    duration_ticks: int = 0
    amplitude: float = 0.0
    f0_hz: float = 0.0
    f1_hz: float = 0.0
    label: str = ""
    fault: FaultSpec | None = None  # bus faults: the window's settings (ticks set on firing)


@dataclass
class _Active:
    ev: TimelineEvent
    start: int
    from_value: float


@dataclass
class Action:
    kind: str  # command, mass, stiffness
    value: float
    mode: int = 0
    clear_fault: bool = False
    fault: FaultSpec | None = None


@dataclass
class Timeline:
    events: list[TimelineEvent]
    period_s: float
    fired: list[tuple[int, str, str]] = field(default_factory=list)  # (tick, kind, label)

    def __post_init__(self) -> None:
        self._timed = sorted((e for e in self.events if e.when is None),
                             key=lambda e: e.at_tick or 0)
        self._waiting = [e for e in self.events if e.when is not None]
        self._armed: list[tuple[int, TimelineEvent]] = []  # condition met, delay running
        self._active: list[_Active] = []
        self._ti = 0
        self.mode = 0
        self.force_cmd_n = 0.0
        self.ended = False  # an `end` event fired: the loop stops before this tick
        self._next = self._timed[0].at_tick if self._timed else None

    @staticmethod
    def parse_condition(when: str) -> tuple[str, str, float] | None:
        """("contact", "", 0) or (signal, op, number); None when it is not one."""
        if when == "contact":
            return ("contact", "", 0.0)
        parts = when.split()
        if len(parts) != 3 or parts[0] not in CONDITION_SIGNALS or parts[1] not in OPS:
            return None
        try:
            return (parts[0], parts[1], float(parts[2]))
        except ValueError:
            return None

    def _holds(self, when: str, plant: Plant) -> bool:
        cond = self.parse_condition(when)
        assert cond is not None
        sig, op, num = cond
        if sig == "contact":
            return plant.state.in_contact
        return OPS[op](CONDITION_SIGNALS[sig](plant), num)

    @property
    def has_faults(self) -> bool:
        return any(e.fault is not None for e in self.events)

    def idle(self, k: int) -> bool:
        return not self._active and not self._waiting and not self._armed and (
            self._next is None or self._next > k)

    def idle_ticks(self, k: int) -> int:
        """How many ticks from ``k`` on are idle (no ``actions`` call needed); 0 if ``k``
        is not. Holds until the next ``actions`` call, which is what changes it."""
        if self._active or self._waiting or self._armed:
            return 0
        return 1 << 62 if self._next is None else max(self._next - k, 0)

    def actions(self, k: int, plant: Plant) -> list[Action]:
        """What to do before SENSOR(k): commands to send, plant changes to make."""
        out: list[Action] = []
        due: list[TimelineEvent] = []
        while self._ti < len(self._timed) and (self._timed[self._ti].at_tick or 0) <= k:
            due.append(self._timed[self._ti])
            self._ti += 1
        self._next = self._timed[self._ti].at_tick if self._ti < len(self._timed) else None
        if self._waiting:
            for e in list(self._waiting):
                if e.when is not None and self._holds(e.when, plant):
                    self._waiting.remove(e)
                    self._armed.append((k + e.delay_ticks, e))
        if self._armed:
            for item in list(self._armed):
                if item[0] <= k:
                    self._armed.remove(item)
                    due.append(item[1])
        for e in due:
            self._fire(e, k, plant, out)
        if self._active:
            for a in list(self._active):
                self._profile(a, k, out)
        return out

    def _fire(self, e: TimelineEvent, k: int, plant: Plant, out: list[Action]) -> None:
        self.fired.append((k, e.kind, e.label))
        if e.kind in ("enable", "disable", "clear_fault", "force"):
            if e.kind == "enable":
                self.mode = 1
            elif e.kind == "disable":
                self.mode = 0
            elif e.kind == "force":
                self.force_cmd_n = e.value
            out.append(Action("command", self.force_cmd_n, self.mode, e.kind == "clear_fault"))
        elif e.kind == "mass":
            out.append(Action("mass", e.value))
        elif e.kind == "stiffness":
            out.append(Action("stiffness", e.value))
        elif e.kind == "end":
            self.ended = True
        elif e.fault is not None:
            f = dataclasses.replace(e.fault, start_tick=k, end_tick=k + e.duration_ticks,
                                    label=e.label)
            out.append(Action("fault", 0.0, fault=f))
        else:  # a profile: ramps start from the value in force now
            start = self.force_cmd_n if e.kind.startswith("force") else plant.params.mass_kg
            self._active.append(_Active(e, k, start))

    def _profile(self, a: _Active, k: int, out: list[Action]) -> None:
        e = a.ev
        n = k - a.start
        if n > e.duration_ticks:
            self._active.remove(a)
            return
        t = n * self.period_s
        frac = n / e.duration_ticks if e.duration_ticks else 1.0
        if e.kind in ("force_ramp", "mass_ramp"):
            v = a.from_value + (e.value - a.from_value) * frac
        elif e.kind == "force_sine":
            v = e.value + e.amplitude * math.sin(2 * math.pi * e.f0_hz * t)
        elif e.kind == "force_chirp":  # linear chirp: phase = 2 pi (f0 t + (f1 - f0) t^2 / 2T)
            span = e.duration_ticks * self.period_s
            v = e.value + e.amplitude * math.sin(
                2 * math.pi * (e.f0_hz * t + (e.f1_hz - e.f0_hz) * t * t / (2 * span)))
        else:
            raise AssertionError(e.kind)
        if n == e.duration_ticks and e.kind in ("force_sine", "force_chirp"):
            v = e.value  # end on the offset, not mid-swing
        if e.kind == "mass_ramp":
            out.append(Action("mass", v))
        else:
            self.force_cmd_n = v
            out.append(Action("command", v, self.mode))
