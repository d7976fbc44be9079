"""The lockstep loop's clean path in C (firmware_c/tools/lockstep_block.c, ctypes).

Under emulation (the vcan VM) every Python bytecode and system call costs 15-30 times its
native price, and a Python tick (SENSOR out, frames in, plant step, 13 record columns)
costs several C <-> C round trips. run_lockstep hands runs of quiet ticks (no timeline
action, no fault window) to this block: the same plant arithmetic (bit for bit), the same
wire layout (taken from protocols' codec here), the same counters. Ticks on which the
contact mode changes or the stroke ends are handed back to the Python plant.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from plant_emulator.physics import Plant
from plant_emulator.wire import WireLayout

if TYPE_CHECKING:
    from plant_emulator.lockstep import TickRecord

LIB_ENV = "FORCEHIL_LOCKSTEP_LIB"
LIB_NAME = "libforcehil_lockstep.so"
ABI_VERSION = 3
DONE, HANDBACK, TIMEOUT, IO_ERROR, BUS_STATE = range(5)

_d, _i32, _u32, _u64, _i64 = (ctypes.c_double, ctypes.c_int32, ctypes.c_uint32,
                              ctypes.c_uint64, ctypes.c_int64)


class _Plant(ctypes.Structure):
    _fields_: ClassVar[list[tuple[str, Any]]] = [
                ("pos_m", _d), ("vel_m_per_s", _d), ("current_a", _d), ("deflection_m", _d),
                ("in_contact", _i32), ("saturated_ticks", _i32),
                ("free_c", _d * 10), ("contact_c", _d * 12),
                ("stiffness", _d), ("damping", _d), ("contact_pos_m", _d),
                ("current_limit_a", _d), ("encoder_resolution_m", _d),
                ("stroke_min_m", _d), ("stroke_max_m", _d)]


class _Wire(ctypes.Structure):
    _fields_: ClassVar[list[tuple[str, Any]]] = [
                ("fd", _i32), ("sensor_id", _u32), ("act_id", _u32),
                ("tick_mask", _u32), ("pos_shift", _u32), ("act_tick_mask", _u32),
                ("i_shift", _u32), ("i_len", _u32), ("state_shift", _u32),
                ("sensor_crc_byte", _u32), ("act_crc_byte", _u32),
                ("pos_mask", _u64), ("i_mask", _u64), ("pos_scale", _d), ("i_scale", _d)]


class _Cols(ctypes.Structure):
    _fields_: ClassVar[list[tuple[str, Any]]] = [(n, ctypes.POINTER(_d)) for n in (
        "pos_m", "enc_pos_m", "vel_m_per_s", "current_a", "i_ref_a", "force_true_n")] + [
        ("in_contact", ctypes.POINTER(ctypes.c_uint8)), ("latency_ns", ctypes.POINTER(_i64)),
        ("wall_ns", ctypes.POINTER(_i64)), ("drive_state", ctypes.POINTER(ctypes.c_uint8))]


class _Result(ctypes.Structure):
    _fields_: ClassVar[list[tuple[str, Any]]] = [
                ("ticks", _i32), ("status", _i32), ("err", _i32), ("drive_state", _i32),
                ("frames_tx", _i64), ("frames_rx", _i64), ("stale", _i64), ("bad_crc", _i64),
                ("i_ref_a", _d), ("latency_ns", _i64), ("wall_ns", _i64)]


_CHOSEN: Path | None = None


def use_library(path: Path) -> None:
    """Where the caller built the library (hil: the user cache of an installed copy); this
    package knows only the source checkout's build/fw."""
    global _CHOSEN
    _CHOSEN = path


def library_path() -> Path:
    env = os.environ.get(LIB_ENV)
    if env:
        return Path(env)
    if _CHOSEN is not None:
        return _CHOSEN
    return Path(__file__).resolve().parent.parent / "build" / "fw" / LIB_NAME


_LIB: ctypes.CDLL | None = None


def load_library() -> ctypes.CDLL | None:
    """The library, or None where it is not built (run_lockstep then ticks in Python)."""
    global _LIB
    if _LIB is not None:
        return _LIB
    path = library_path()
    if not path.is_file():
        return None
    lib = ctypes.CDLL(str(path))
    sizes = [ctypes.sizeof(t) for t in (_Plant, _Wire, _Cols, _Result)]
    if lib.lb_abi_version() != ABI_VERSION or [lib.lb_sizes(i) for i in range(4)] != sizes:
        raise RuntimeError(f"{path}: ABI mismatch with plant_emulator/lockstep_c.py "
                           "(rebuild: cmake --build build/fw)")
    lib.lb_run.argtypes = [ctypes.POINTER(_Wire), ctypes.POINTER(_Plant),
                           ctypes.POINTER(_Cols), _i64, ctypes.c_int, ctypes.POINTER(_Result)]
    lib.lb_run.restype = ctypes.c_int
    _LIB = lib
    return lib


@dataclass
class BlockResult:
    ticks: int
    status: int
    err: int
    drive_state: int
    i_ref_a: float  # HANDBACK: the ACTUATION of the tick handed back
    latency_ns: int
    wall_ns: int


class CBlock:
    """One socket's C tick block; ``run`` appends the ticks it did to the record."""

    def __init__(self, lib: ctypes.CDLL, fd: int, sensor_id: int, act_id: int,
                 cap: int = 512) -> None:
        self._run = lib.lb_run
        wl = WireLayout.of(sensor_id, act_id)
        self.wire = _Wire(fd=fd, sensor_id=sensor_id, act_id=act_id, tick_mask=wl.tick_mask,
                          pos_shift=wl.pos_shift, act_tick_mask=wl.a_tick_mask,
                          i_shift=wl.i_shift, i_len=wl.i_len, state_shift=wl.state_shift,
                          sensor_crc_byte=wl.s_crc_byte, act_crc_byte=wl.a_crc_byte,
                          pos_mask=wl.pos_mask, i_mask=wl.i_mask, pos_scale=wl.pos_scale,
                          i_scale=wl.i_scale)
        self.cap = cap
        self._bufs = {n: (_d * cap)() for n in ("pos_m", "enc_pos_m", "vel_m_per_s",
                                                "current_a", "i_ref_a", "force_true_n")}
        self._contact = (ctypes.c_uint8 * cap)()
        self._state = (ctypes.c_uint8 * cap)()
        self._lat, self._wall = (_i64 * cap)(), (_i64 * cap)()
        self.cols = _Cols(**self._bufs, in_contact=self._contact, latency_ns=self._lat,
                          wall_ns=self._wall, drive_state=self._state)
        self.plant = _Plant()
        self.result = _Result()
        self._parts: object = None
        self.frames_tx = self.frames_rx = self.stale = self.bad_crc = 0

    def run(self, plant: Plant, k0: int, n: int, rec: TickRecord, force_cmd: float,
            mass: float) -> BlockResult | None:
        """Up to ``n`` (<= cap) ticks from ``k0``; None when the plant cannot go to C now."""
        parts = plant.block_parts()
        if parts is None:
            return None
        cp = self.plant
        if parts is not self._parts:  # rebuilt (mass or stiffness change): reload
            free, contact, (k, d, c, lim, enc_r, lo, hi) = parts
            cp.free_c[:] = free
            cp.contact_c[:] = contact
            cp.stiffness, cp.damping, cp.contact_pos_m = k, d, c
            cp.current_limit_a, cp.encoder_resolution_m = lim, enc_r
            cp.stroke_min_m, cp.stroke_max_m = lo, hi
            self._parts = parts
        s = plant.state
        cp.pos_m, cp.vel_m_per_s, cp.current_a, cp.deflection_m = (
            s.pos_m, s.vel_m_per_s, s.current_a, s.deflection_m)
        cp.in_contact = s.in_contact
        cp.saturated_ticks = 0
        r = self.result
        r.frames_tx = r.frames_rx = r.stale = r.bad_crc = 0
        m = self._run(ctypes.byref(self.wire), ctypes.byref(cp), ctypes.byref(self.cols),
                      k0, n, ctypes.byref(r))
        self.frames_tx += r.frames_tx
        self.frames_rx += r.frames_rx
        self.stale += r.stale
        self.bad_crc += r.bad_crc
        if m:
            s.pos_m, s.vel_m_per_s, s.current_a, s.deflection_m = (
                cp.pos_m, cp.vel_m_per_s, cp.current_a, cp.deflection_m)
            plant.saturated_ticks += cp.saturated_ticks
            b = self._bufs
            rec.tick.extend(range(k0, k0 + m))
            for name, buf in b.items():
                getattr(rec, name).extend(buf[:m])
            rec.in_contact.extend([s.in_contact] * m)
            rec.force_cmd_n.extend([force_cmd] * m)
            rec.mass_kg.extend([mass] * m)
            rec.latency_ns.extend(self._lat[:m])
            rec.drive_state.extend(self._state[:m])
            rec.wall_ns.extend(self._wall[:m])
        return BlockResult(m, r.status, r.err, r.drive_state, r.i_ref_a, r.latency_ns,
                           r.wall_ns)
