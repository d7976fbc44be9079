"""A fast codec for the hot tick loop, derived at import from the DBC.

cantools encodes a frame in tens of microseconds; the lockstep loop needs a few. This
codec packs and unpacks little-endian integer signals with plain integer arithmetic,
using each signal's start bit, length, sign and scale as the DBC states them, so no
layout is written twice. Tests hold it to cantools and to protocols/vectors/.

The E2E-protected messages (protocols/e2e.toml) get their CRC on encoding, for the
identifier of ``node_id`` (node 1, the DBC's, unless told) or the ``can_id`` given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocols import frame_id, load_db
from protocols.e2e import Protection, protection


@dataclass(frozen=True)
class _Sig:
    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float
    mask: int
    is_int: bool


class MessageCodec:
    def __init__(self, name: str, node_id: int = 1) -> None:
        msg = load_db().get_message_by_name(name)
        self.name = name
        self.e2e: Protection | None = protection(name)
        self.can_id = frame_id(name, node_id)
        self.length = msg.length
        self.signals: list[_Sig] = []
        for s in msg.signals:
            if s.byte_order != "little_endian" or s.is_float:
                raise ValueError(f"{name}.{s.name}: only little-endian integer signals")
            self.signals.append(_Sig(
                s.name, s.start, s.length, s.is_signed, float(s.scale), float(s.offset),
                (1 << s.length) - 1, float(s.scale) == 1.0 and float(s.offset) == 0.0,
            ))
        self._by_name = {s.name: s for s in self.signals}

    def encode(self, values: dict[str, float], can_id: int | None = None) -> bytes:
        """The frame's data; a protected message's CRC is computed (any given is ignored)."""
        word = 0
        for s in self.signals:
            raw = round((values.get(s.name, 0.0) - s.offset) / s.scale)
            lo = -(1 << (s.length - 1)) if s.signed else 0
            hi = (1 << (s.length - 1)) - 1 if s.signed else s.mask
            if not lo <= raw <= hi:
                raise ValueError(f"{self.name}.{s.name}: {values.get(s.name)!r} does not fit")
            word |= (raw & s.mask) << s.start
        data = word.to_bytes(self.length, "little")
        if self.e2e is not None:
            data = self.e2e.protect(self.can_id if can_id is None else can_id, data)
        return data

    def e2e_problem(self, data: bytes, can_id: int | None = None) -> str | None:
        """Why this frame fails its E2E check (None: it passes, or is not protected)."""
        if self.e2e is None:
            return None
        return self.e2e.problem(self.can_id if can_id is None else can_id, data)

    def decode(self, data: bytes) -> dict[str, float]:
        if len(data) != self.length:
            raise ValueError(f"{self.name}: {len(data)} data bytes, expected {self.length}")
        word = int.from_bytes(data, "little")
        out: dict[str, float] = {}
        for s in self.signals:
            raw = (word >> s.start) & s.mask
            if s.signed and raw >> (s.length - 1):
                raw -= 1 << s.length
            out[s.name] = raw if s.is_int else raw * s.scale + s.offset
        return out

    def decode_many(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """decode() of many frames at once, for traces of millions of frames: ``rows`` is
        (n, 8) bytes, zero past the message's length; integer signals come back as float64."""
        word = np.ascontiguousarray(rows, dtype=np.uint8).view("<u8").reshape(-1)
        out: dict[str, np.ndarray] = {}
        for s in self.signals:
            raw = ((word >> np.uint64(s.start)) & np.uint64(s.mask)).astype(np.int64)
            if s.signed:
                raw = np.where(raw >> (s.length - 1), raw - (1 << s.length), raw)
            out[s.name] = raw.astype(np.float64) if s.is_int else raw * s.scale + s.offset
        return out

    def signal(self, name: str) -> _Sig:
        return self._by_name[name]
