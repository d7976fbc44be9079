"""E2E protection of the control frames (protocols/e2e.toml): CRC-8/SAE-J1850 over the
frame's identifier (low byte, high byte) and its data bytes other than the CRC's.

The CRC and counter signals are the DBC's; this module takes the CRC's byte from there and
its parameters from e2e.toml, so the C side (generated from the same files) and this one
cannot disagree. ``crc_state`` and ``crc_word`` are the tick loop's fast path: the
identifier's part of the CRC is computed once, a frame's data as one integer.
"""

from __future__ import annotations

import functools
import tomllib
from collections.abc import Callable
from dataclasses import dataclass

from protocols import HERE, load_db

E2E_PATH = HERE / "e2e.toml"


@functools.cache
def load_e2e() -> dict:
    with E2E_PATH.open("rb") as f:
        cfg = tomllib.load(f)
    c = cfg["crc"]
    if c["width"] != 8 or c["reflected"]:
        raise ValueError(f"{E2E_PATH.name}: [crc] only a non-reflected 8-bit CRC is supported")
    if cfg["data_id"]["bytes"] != 2:
        raise ValueError(f"{E2E_PATH.name}: [data_id] bytes must be 2 (11-bit identifiers)")
    return cfg


@functools.cache
def crc_table() -> tuple[int, ...]:
    poly = int(load_e2e()["crc"]["poly"])
    out = []
    for b in range(256):
        r = b
        for _ in range(8):
            r = ((r << 1) ^ poly) & 0xFF if r & 0x80 else (r << 1) & 0xFF
        out.append(r)
    return tuple(out)


def crc8(data: bytes, register: int | None = None) -> int:
    """CRC-8/SAE-J1850 of ``data`` (final XOR applied); ``register`` continues a CRC."""
    cfg = load_e2e()["crc"]
    t = crc_table()
    r = int(cfg["init"]) if register is None else register
    for b in data:
        r = t[r ^ b]
    return r ^ int(cfg["xorout"])


def crc_state(can_id: int) -> int:
    """The CRC register after the data id (the identifier, low byte then high byte)."""
    t = crc_table()
    r = t[int(load_e2e()["crc"]["init"]) ^ (can_id & 0xFF)]
    return t[r ^ ((can_id >> 8) & 0xFF)]


@dataclass(frozen=True)
class Protection:
    """Where a protected message keeps its CRC and its alive counter."""

    message: str
    crc_byte: int  # the CRC's data byte
    counter: str  # the alive counter signal
    max_delta: int | None  # COMMAND: how far ahead a counter may be

    def crc(self, can_id: int, data: bytes) -> int:
        """The CRC this frame should carry."""
        body = data[:self.crc_byte] + data[self.crc_byte + 1:]
        t = crc_table()
        r = crc_state(can_id)
        for b in body:
            r = t[r ^ b]
        return r ^ int(load_e2e()["crc"]["xorout"])

    def protect(self, can_id: int, data: bytes) -> bytes:
        """``data`` with its CRC byte set for ``can_id``."""
        b = bytearray(data)
        b[self.crc_byte] = self.crc(can_id, data)
        return bytes(b)

    def problem(self, can_id: int, data: bytes) -> str | None:
        """Why this frame fails its E2E check, or None."""
        if len(data) <= self.crc_byte:
            return f"{self.message}: {len(data)} data bytes, no CRC byte {self.crc_byte}"
        want = self.crc(can_id, data)
        if data[self.crc_byte] != want:
            return (f"{self.message} 0x{can_id:03x}: CRC 0x{data[self.crc_byte]:02x}, expected "
                    f"0x{want:02x}")
        return None


@functools.cache
def protections() -> dict[str, Protection]:
    """Every protected message by name (SENSOR, ACTUATION, COMMAND)."""
    db = load_db()
    out: dict[str, Protection] = {}
    for name, m in load_e2e()["messages"].items():
        msg = db.get_message_by_name(name)
        sig = msg.get_signal_by_name(m["crc"])
        if sig.length != 8 or sig.start % 8 or sig.byte_order != "little_endian":
            raise ValueError(f"{name}.{sig.name}: an E2E CRC must be one whole byte")
        msg.get_signal_by_name(m["counter"])  # KeyError names it if the DBC lacks it
        md = m.get("max_delta")
        out[name] = Protection(name, sig.start // 8, m["counter"], None if md is None else int(md))
    return out


def protection(message: str) -> Protection | None:
    return protections().get(message)


def crc_word(state: int, word: int, crc_byte: int) -> int:
    """The CRC of a frame given as one little-endian integer (its CRC byte skipped),
    from ``state = crc_state(can_id)``."""
    return word_crc(state, crc_byte)(word)


def word_crc(state: int, crc_byte: int) -> Callable[[int], int]:
    """``crc_word`` for one identifier and CRC byte, as a closure: the tick loop's
    per-frame cost (iterating bytes is about 3 times faster than shifting the integer)."""
    t = crc_table()
    x = int(load_e2e()["crc"]["xorout"])
    if crc_byte == 7:
        def crc7(word: int) -> int:
            r = state
            for b in word.to_bytes(8, "little")[:7]:
                r = t[r ^ b]
            return r ^ x
        return crc7

    def crc(word: int) -> int:
        d = word.to_bytes(8, "little")
        r = state
        for b in d[:crc_byte] + d[crc_byte + 1:]:
            r = t[r ^ b]
        return r ^ x
    return crc
