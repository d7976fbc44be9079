"""Bus fault injection for the lockstep loop: what the plant's node does to the frames it
sends (SENSOR, COMMAND) and receives (ACTUATION) while a fault window is open.

The plant is the node that sends SENSOR and receives ACTUATION, so SENSOR and COMMAND
faults are applied before sending and ACTUATION faults after receiving. Faults are
timeline events (``plant_emulator.timeline.FAULT_KINDS``); the tick loop hands each one
to ``FaultInjector.start`` when it fires and runs a tick through ``FaultInjector.tick``
only while a fault is open or its effects (delayed frames) are pending, so the fault-free
path stays as it is.

The injector predicts which SENSOR frames the drive accepts (ticks must increase, the E2E
CRC must hold) and waits only for those answers; for a frame it corrupted itself whose CRC
still holds (a multi-bit corruption: one in 256) it cannot know, so it waits briefly and
then holds the previous current, as the amplifier of a real drive would. A corrupted
ACTUATION is applied only if its CRC still holds.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from protocols import frame_id, tick_mask
from protocols.codec import MessageCodec

_SENSOR = MessageCodec("SENSOR")
TICK_MASK = tick_mask()
TICK_HALF = (TICK_MASK + 1) >> 1
FAULT_MESSAGES = ("SENSOR", "ACTUATION", "COMMAND")
CORRUPTIONS = ("length", "bits", "value", "low_bit")
_POS = _SENSOR.signal("pos_m")
# a flipped position bit at or above this one moves the encoder by >= 10.7 mm: beyond the
# drive's plausible step (DRIVE_VEL_PLAUSIBLE_M_PER_S x period_s x ticks since the last good
# frame) for every frame of a run the drive rejects, so always detectable
VALUE_BIT_MIN = _POS.start + 30
# "low_bit": one of the position's lowest bits (a jump of 10 pm to 5.2 um): well inside the
# plausible step, so without the E2E CRC the drive would take it as a position
LOW_BIT_SPAN = 20
BABBLE_DATA = b"\xff" * 8  # as a COMMAND: mode 15, invalid


@dataclass
class FaultSpec:
    """One fault window, in ticks (``end_tick`` exclusive)."""

    kind: str  # drop, delay, duplicate, reorder, corrupt, bus_silence, babble
    start_tick: int
    end_tick: int
    message: str = ""  # SENSOR, ACTUATION, COMMAND (not for bus_silence, babble)
    rate: float = 1.0  # fraction of the message's frames hit (seeded)
    seed: int = 0
    delay_ticks: int = 0
    corruption: str = "bits"
    n_bits: int = 1
    can_id: int = 0
    per_tick: int = 1
    starve: bool = True  # babble on a higher-priority id: the plant's frames lose arbitration
    label: str = ""
    rng: random.Random = field(default_factory=random.Random, repr=False)

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)

    def hits(self) -> bool:
        return self.rate >= 1.0 or self.rng.random() < self.rate


@dataclass
class FaultStats:
    injected: dict[str, int] = field(default_factory=dict)  # "drop SENSOR" -> frames
    missed_actuations: int = 0  # ticks the plant held the previous current
    corrupt_actuations: int = 0

    def count(self, what: str, n: int = 1) -> None:
        self.injected[what] = self.injected.get(what, 0) + n

    def to_dict(self) -> dict[str, Any]:
        return {"injected": dict(self.injected), "missed_actuations": self.missed_actuations,
                "corrupt_actuations": self.corrupt_actuations}


class FaultInjector:
    """Open fault windows, frames held back, and the predicted drive tick sequence."""

    def __init__(self, fired: list[tuple[int, str, str]], node_id: int = 1) -> None:
        self.fired = fired  # the timeline's: window ends go there too
        self._codecs = {m: MessageCodec(m, node_id) for m in ("SENSOR", "ACTUATION")}
        self._ids = {m: frame_id(m, node_id) for m in ("SENSOR", "ACTUATION")}
        self.open: list[FaultSpec] = []
        self.delayed: list[tuple[int, int, str, bytes]] = []  # (due tick, seq, message, data)
        self.act_delayed: list[tuple[int, float]] = []  # (due tick, i_ref_a)
        self.held_act: bytes | None = None  # a reordered ACTUATION
        self.acc: int | None = None  # the drive's last accepted SENSOR tick, None: unknown
        self.stats = FaultStats()
        self._seq = 0

    @property
    def busy(self) -> bool:
        return bool(self.open or self.delayed or self.act_delayed or self.held_act)

    def start(self, f: FaultSpec, k: int) -> None:
        if not self.busy:
            self.acc = (k - 1) & TICK_MASK  # lockstep so far: every tick answered
        self.open.append(f)

    def _close(self, k: int) -> None:
        for f in list(self.open):
            if k >= f.end_tick:
                self.open.remove(f)
                self.fired.append((k, f"{f.kind}_end", f.label))

    def _active(self, message: str) -> list[FaultSpec]:
        return [f for f in self.open if f.message == message]

    def starved(self) -> bool:
        return any(f.kind == "bus_silence" or (f.kind == "babble" and f.starve)
                   for f in self.open)

    def outgoing(self, k: int, message: str, data: bytes) -> list[tuple[bytes, bool]]:
        """The frames to send now for one ``message`` frame of this tick: (data, clean)."""
        if self.starved():
            self.stats.count(f"lost {message}")
            return []
        out: list[tuple[bytes, bool]] = [(data, True)]
        for f in self._active(message):
            if not out or not f.hits():
                continue
            what = f"{f.kind} {message}"
            if f.kind == "drop":
                out = []
            elif f.kind == "delay":
                self._seq += 1
                self.delayed.append((k + f.delay_ticks, self._seq, message, out[0][0]))
                out = []
            elif f.kind == "reorder":  # sent after the next tick's frame
                self._seq += 1
                self.delayed.append((k + 1, self._seq + 1_000_000, message, out[0][0]))
                out = []
            elif f.kind == "duplicate":
                out = out + out
            elif f.kind == "corrupt":
                out = [(self._corrupt(f, d), False) for d, _ in out]
            self.stats.count(what, max(1, len(out)))
        return out

    def _corrupt(self, f: FaultSpec, data: bytes) -> bytes:
        if f.corruption == "length":
            return data[: f.rng.randrange(0, 8)]  # classic CAN: 0..7 instead of 8
        w = int.from_bytes(data, "little")
        if f.corruption == "value":
            # at the source (the encoder, before the frame is protected): its CRC holds,
            # only the drive's plausibility check can tell
            w ^= 1 << f.rng.randrange(VALUE_BIT_MIN, _POS.start + _POS.length)
            codec = self._codecs.get(f.message)
            out = w.to_bytes(8, "little")
            return out if codec is None or codec.e2e is None else \
                codec.e2e.protect(self._ids[f.message], out)
        if f.corruption == "low_bit":
            w ^= 1 << (_POS.start + f.rng.randrange(LOW_BIT_SPAN))
        else:
            for b in f.rng.sample(range(64), min(max(f.n_bits, 1), 64)):
                w ^= 1 << b
        return w.to_bytes(8, "little")

    def due(self, k: int) -> tuple[list[tuple[str, bytes]], list[tuple[str, bytes]]]:
        """Held-back frames due at tick ``k``: (before this tick's frames, after them: the
        reordered ones)."""
        if not self.delayed:
            return [], []
        now = sorted(d for d in self.delayed if d[0] <= k)
        self.delayed = [d for d in self.delayed if d[0] > k]
        before = [(m, d) for _, seq, m, d in now if seq < 1_000_000]
        after = [(m, d) for _, seq, m, d in now if seq >= 1_000_000]
        return before, after

    def classify_sensor(self, data: bytes, clean: bool) -> tuple[str, int]:
        """("expect"|"maybe"|"none", tick field): will the drive answer this SENSOR?"""
        if len(data) != 8:
            return ("none", -1)  # wrong length: never accepted
        t = int.from_bytes(data, "little") & TICK_MASK
        if not clean and self._codecs["SENSOR"].e2e_problem(data) is not None:
            return ("none", t)  # the drive's CRC check rejects it: its sequence stays
        if clean and self.acc is not None:
            diff = (t - self.acc) & TICK_MASK
            if 0 < diff < TICK_HALF:
                self.acc = t
                return ("expect", t)
            return ("none", t)
        self.acc = None  # a corrupted frame may or may not move the drive's sequence
        return ("maybe", t)

    def actuation(self, k: int, i_ref_a: float | None, data: bytes | None,
                  decode: Callable[[bytes], tuple[int, float]]) -> float | None:
        """ACTUATION faults on the frame received for this tick; None: hold the current."""
        if self.act_delayed:
            due = [x for x in self.act_delayed if x[0] <= k]
            self.act_delayed = [x for x in self.act_delayed if x[0] > k]
        else:
            due = []
        if self.held_act is not None:  # the reordered frame arrives after its successor
            self.stats.count("reorder ACTUATION")
            self.held_act = None
        if i_ref_a is not None and data is not None:
            for f in self._active("ACTUATION"):
                if i_ref_a is None or data is None or not f.hits():
                    continue
                if f.kind in ("drop", "delay", "reorder"):
                    if f.kind == "delay":
                        self.act_delayed.append((k + f.delay_ticks, i_ref_a))
                    elif f.kind == "reorder":
                        self.held_act = data
                    self.stats.count(f"{f.kind} ACTUATION")
                    i_ref_a = data = None
                elif f.kind == "duplicate":
                    self.stats.count("duplicate ACTUATION")  # the copy is stale: no effect
                elif f.kind == "corrupt":
                    self.stats.count("corrupt ACTUATION")
                    bad = self._corrupt(f, data)
                    if len(bad) != 8 or self._codecs["ACTUATION"].e2e_problem(bad) is not None:
                        i_ref_a = data = None  # the plant's checks reject it: hold
                    else:
                        tick, i = decode(bad)
                        if tick != (k & TICK_MASK):
                            i_ref_a = data = None  # no longer this tick's: dropped
                        else:
                            self.stats.corrupt_actuations += 1
                            i_ref_a, data = i, bad  # the amplifier limit still clamps it
        if due:
            i_ref_a = due[-1][1] if i_ref_a is None else i_ref_a
        return i_ref_a

    def begin_tick(self, k: int) -> None:
        """Close the windows that end at ``k`` (their ``<kind>_end`` event fires now)."""
        self._close(k)

    def babble(self) -> list[tuple[int, bytes]]:
        out: list[tuple[int, bytes]] = []
        for f in self.open:
            if f.kind == "babble":
                out += [(f.can_id, BABBLE_DATA)] * f.per_tick
                self.stats.count(f"babble 0x{f.can_id:03x}", f.per_tick)
        return out
