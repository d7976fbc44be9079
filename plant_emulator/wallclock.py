"""The wall-clock tick loop: the plant paces ticks by CLOCK_MONOTONIC, as a real drive's
world would, and measures what lockstep hides: actuation latency, jitter, late actuations.

Per tick k the loop busy-waits until t_k = t_0 + k Ts (sleeping wakes up tens of
microseconds late too often at 10 kHz), sends SENSOR(k) and polls for ACTUATION(k) until
the tick's deadline. An ACTUATION that misses it is late: the amplifier keeps the previous
current over [t_k, t_k+1), as on a real drive, the tick is counted as missed and the late
frame, when it comes, is discarded (counted as stale). The plant then integrates the
interval with the current it held. Lateness (how long after t_k SENSOR(k) went out) and
overruns (a tick whose work ran past t_k+1) say how well the loop kept time.

Under SCHED_FIFO the wait is hybrid (hybrid_spin_ns): sleep, then spin the last part of
the tick. Spinning all the time gets the task stopped for ~50 ms each second (the kernel's
real-time throttling, sched_rt_runtime_us 950000 of 1000000: the normal tasks pinned to
that CPU are owed their share); sleeping a fifth of each tick leaves them that share in
small pieces, and the spin hides the late wake-ups of the sleep (on these VMs a 50 us
spin still let 1 % of wake-ups through late, 80 us hardly any).
"""

from __future__ import annotations

import gc
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant_emulator.errors import RigError
from plant_emulator.lockstep import (
    CAN_FRAME,
    Bus,
    Frame,
    LockstepResult,
    TickRecord,
)
from plant_emulator.physics import Plant
from plant_emulator.timeline import Timeline
from plant_emulator.wire import WireLayout


@dataclass
class RealtimeReport:
    """What real-time settings were asked for and what the OS granted."""

    granted: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)

    def text(self) -> str:
        parts = [f"granted: {', '.join(self.granted)}" if self.granted else "",
                 f"not permitted: {'; '.join(self.refused)}" if self.refused else ""]
        return " ".join(p for p in parts if p) or "default scheduling"


def realtime_setup(*, fifo: bool = False, lock_memory: bool = False,
                   cpu: int | None = None, priority: int = 50) -> RealtimeReport:
    """SCHED_FIFO, mlockall and CPU pinning, each optional; a refusal is reported (with
    what to do about it), never fatal: the loop still runs, just with more jitter."""
    rep = RealtimeReport()
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
            rep.granted.append(f"pinned to CPU {cpu}")
        except (OSError, ValueError) as e:
            rep.refused.append(f"CPU pinning to {cpu}: {e} (valid CPUs: "
                               f"{sorted(os.sched_getaffinity(0))})")
    if fifo:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            rep.granted.append(f"SCHED_FIFO {priority}")
        except (OSError, AttributeError) as e:
            rep.refused.append(f"SCHED_FIFO: {e} (needs root or CAP_SYS_NICE, or an "
                               "rtprio limit in /etc/security/limits.conf)")
    if lock_memory:
        try:
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.mlockall(3) != 0:  # MCL_CURRENT | MCL_FUTURE
                err = ctypes.get_errno()
                raise OSError(err, os.strerror(err))
            rep.granted.append("mlockall")
        except OSError as e:
            rep.refused.append(f"mlockall: {e} (needs CAP_IPC_LOCK or a memlock limit)")
    return rep


def quietest_cpu(interrupts: str | None = None) -> int:
    """Of the CPUs this process may run on, the one that has served the fewest device
    interrupts (/proc/interrupts, numbered lines; timer and IPI lines left out): an
    interrupt and its softirq stop a spinning SCHED_FIFO loop too (here the disk's
    completions all went to CPU 1). ``interrupts`` is the file's text, for tests."""
    allowed = sorted(os.sched_getaffinity(0))
    try:
        text = interrupts if interrupts is not None else Path("/proc/interrupts").read_text()
    except OSError:
        return allowed[-1]
    lines = text.splitlines()
    cpus = [int(c[3:]) for c in lines[0].split()] if lines else []
    load = dict.fromkeys(cpus, 0)
    for line in lines[1:]:
        f = line.split()
        if not f or not f[0].rstrip(":").isdigit():
            continue
        for c, v in zip(cpus, f[1:1 + len(cpus)], strict=False):
            if v.isdigit():
                load[c] += int(v)
    cands = [c for c in allowed if c in load] or allowed
    return min(cands, key=lambda c: (load.get(c, 0), -c))


def rt_throttling() -> str:
    """The kernel's real-time throttling as set now (what a SCHED_FIFO spin runs into)."""
    try:
        rt = int(Path("/proc/sys/kernel/sched_rt_runtime_us").read_text())
        period = int(Path("/proc/sys/kernel/sched_rt_period_us").read_text())
    except (OSError, ValueError):
        return "unknown"
    if rt < 0:
        return "off (sched_rt_runtime_us -1)"
    return (f"sched_rt_runtime_us {rt} of sched_rt_period_us {period}: a FIFO task that "
            f"never sleeps is stopped for {(period - rt) / 1e3:g} ms each period")


@dataclass
class PacingStats:
    ticks: int
    period_ns: int
    wall_s: float
    lateness_ns: np.ndarray  # per tick: when the tick started after its boundary
    overruns: int  # ticks whose work ended after the next boundary
    # runs of consecutive overruns: one stall of 3 ms is 30 overruns at 10 kHz, as the
    # loop catches up on every tick it owes (None where not counted)
    overrun_events: int | None = None

    def to_dict(self) -> dict[str, float]:
        lat = self.lateness_ns
        ideal = self.ticks * self.period_ns / 1e9
        return {
            "ticks": self.ticks, "period_us": self.period_ns / 1e3, "wall_s": self.wall_s,
            "mean_rate_hz": self.ticks / self.wall_s if self.wall_s > 0 else math.nan,
            "rate_error_pct": (ideal / self.wall_s - 1) * 100 if self.wall_s > 0 else math.nan,
            "lateness_p50_us": float(np.percentile(lat, 50)) / 1e3 if len(lat) else math.nan,
            "lateness_p99_us": float(np.percentile(lat, 99)) / 1e3 if len(lat) else math.nan,
            "lateness_max_us": float(np.max(lat)) / 1e3 if len(lat) else math.nan,
            "overruns": self.overruns,
            "overrun_pct": 100 * self.overruns / self.ticks if self.ticks else math.nan,
            **({} if self.overrun_events is None else {"overrun_events": self.overrun_events}),
        }


SLEEP_SHARE = 0.2  # of each tick left to the other tasks of the CPU under SCHED_FIFO


def hybrid_spin_ns(period_s: float, sleep_share: float = SLEEP_SHARE) -> int:
    """The spin for wait_until under SCHED_FIFO: all of the tick but ``sleep_share``.
    A share below the throttling's 5 % brings the 50 ms stops back once the sleeps'
    own overhead is counted (measured with a 90 % spin); 20 % keeps clear of it."""
    if not 0.0 < sleep_share < 1.0:
        raise ValueError(f"sleep_share must be in (0, 1), got {sleep_share!r}")
    return round(period_s * 1e9 * (1.0 - sleep_share))


def wait_until(due: int, spin_ns: int) -> int:
    """Sleep until ``spin_ns`` before ``due`` (``spin_ns`` < 0: never sleep), then
    busy-wait on CLOCK_MONOTONIC to it; returns the time it got there. See the module
    docstring and hybrid_spin_ns for why the two parts."""
    now = time.monotonic_ns
    t = now()
    if spin_ns >= 0 and due - t > spin_ns:
        time.sleep((due - t - spin_ns) / 1e9)
        t = now()
    while t < due:
        t = now()
    return t


def pace(n_ticks: int, period_s: float, work: Callable[[int], None] | None = None,
         spin_ns: int = -1, *, no_gc: bool = True) -> PacingStats:
    """The pacing loop alone (no bus): wait to each boundary, then ``work(k)``; busy-wait
    only when ``spin_ns`` < 0, else sleep until spin_ns before the boundary.
    The mean rate is taken from t_0 to the last boundary reached, so a loop that keeps
    its schedule shows the clock's rate, not the loop's. ``no_gc``: the cyclic garbage
    collector is off for the loop (a full collection of a big heap takes milliseconds;
    what ``work`` allocates is freed by reference counting anyway)."""
    if n_ticks < 1:
        raise ValueError(f"n_ticks must be >= 1, got {n_ticks!r}")
    if not (math.isfinite(period_s) and period_s > 0):
        raise ValueError(f"period_s must be > 0, got {period_s!r}")
    now = time.monotonic_ns
    period = round(period_s * 1e9)
    late = np.zeros(n_ticks, dtype=np.int64)
    overrun = np.zeros(n_ticks, dtype=bool)
    gc_was = gc.isenabled()
    if no_gc:
        gc.disable()
    try:
        t0 = now() + period
        for k in range(n_ticks):
            due = t0 + k * period
            t = now()
            if t > due + period:  # the previous tick's work ran past this tick's end too
                overrun[k] = True
            t = wait_until(due, spin_ns)
            late[k] = t - due
            if work is not None:
                work(k)
    finally:
        if gc_was:
            gc.enable()
    wall = (t0 + (n_ticks - 1) * period + int(late[-1]) - t0) / 1e9
    # ticks are counted between the first and the last boundary: n - 1 periods
    return PacingStats(n_ticks - 1, period, wall, late, int(overrun.sum()),
                       int(np.count_nonzero(overrun[1:] & ~overrun[:-1]) + overrun[0]))


@dataclass
class WallclockResult(LockstepResult):
    missed: int = 0  # ticks without their ACTUATION by the deadline (previous current held)
    overruns: int = 0
    lateness_ns: list[int] = field(default_factory=list)

    def timing(self, period_s: float) -> dict[str, float]:
        lat = np.asarray(self.lateness_ns, dtype=np.int64)
        st = PacingStats(max(len(lat) - 1, 0), round(period_s * 1e9),
                         max(len(lat) - 1, 0) * period_s + (lat[-1] / 1e9 if len(lat) else 0),
                         lat, self.overruns).to_dict()
        st.update({"missed": self.missed, "stale": self.stale_actuations,
                   "missed_per_s": self.missed / (self.ticks_done * period_s)
                   if self.ticks_done else math.nan})
        return st


def run_wallclock(
    bus: Bus,
    plant: Plant,
    n_ticks: int,
    timeline: Timeline,
    record: TickRecord,
    frames: list[Frame],
    *,
    period_s: float,
    deadline_frac: float = 0.8,
    spin_ns: int = -1,
    ack_timeout_s: float = 2.0,
    on_block: Callable[[int], None] | None = None,
    block_ticks: int = 2000,
    alive: Callable[[], str | None] | None = None,
    stop: list[str] | None = None,
) -> WallclockResult:
    """``n_ticks`` ticks paced at ``period_s``; ACTUATION(k) counts if it arrives before
    t_k + deadline_frac Ts (the rest of the tick is the plant's step). The record's
    latency_ns is -1 for a missed tick. A drive silent for ``ack_timeout_s`` ends the run."""
    sock = bus.sock
    send, recv = sock.send, sock.recv
    pack, unpack = CAN_FRAME.pack, CAN_FRAME.unpack
    sensor_id, act_id = bus.ids["SENSOR"], bus.ids["ACTUATION"]
    wl = WireLayout.of(sensor_id, act_id)  # hot-path locals from here on
    tick_mask, pos_mask, pos_shift, pos_scale = wl.tick_mask, wl.pos_mask, wl.pos_shift, \
        wl.pos_scale
    a_tick_mask, i_shift, i_mask, i_len, i_scale, i_sign = (
        wl.a_tick_mask, wl.i_shift, wl.i_mask, wl.i_len, wl.i_scale, wl.i_sign)
    s_crc_byte, a_crc_byte = wl.s_crc_byte, wl.a_crc_byte  # E2E: protocols/e2e.toml
    s_crc, a_crc = wl.s_crc, wl.a_crc
    now = time.monotonic_ns
    wall_clock = time.time_ns
    period = round(period_s * 1e9)
    deadline_ns = round(period * deadline_frac)
    silent_ns = round(ack_timeout_s * 1e9)
    sock.setblocking(False)
    force_cmd = 0.0
    i_ref = 0.0  # the current the amplifier holds
    frames_tx = frames_rx = stale = missed = overruns = 0
    lateness: list[int] = []
    state = plant.state
    rec = record
    stop = stop if stop is not None else []
    error: RigError | None = None
    t_start = time.monotonic()
    last_heard = now()
    t0 = now() + 10 * period  # a little slack for the first tick's set-up
    try:
        for k in range(n_ticks):
            if stop:
                raise RigError("hil", f"stopped by {stop[0]}", tick=k)
            due = t0 + k * period
            if not timeline.idle(k):
                for a in timeline.actions(k, plant):
                    if a.kind == "command":
                        bus.send_command(a.mode, a.value, clear_fault=a.clear_fault)
                        frames_tx += 1
                    elif a.kind == "mass":
                        plant.set_mass(a.value)
                    elif a.kind == "stiffness":
                        plant.set_stiffness(a.value)
                force_cmd = timeline.force_cmd_n
            enc = plant.encoder_pos_m()
            raw_pos = round(enc / pos_scale)
            word = (k & tick_mask) | ((raw_pos & pos_mask) << pos_shift)
            word |= s_crc(word) << (8 * s_crc_byte)
            data = word.to_bytes(8, "little")
            frame = pack(sensor_id, 8, data)
            t = now()
            if t > due + period:
                overruns += 1
            t = wait_until(due, spin_ns)
            lateness.append(t - due)
            t_wall = wall_clock()  # see TickRecord.wall_ns
            send(frame)
            t_sent = now()
            frames_tx += 1
            want = k & a_tick_mask
            got = False
            lat = -1
            deadline = due + deadline_ns
            while True:
                try:
                    buf = recv(16)
                except BlockingIOError:
                    t = now()
                    if t >= deadline:
                        break
                    continue
                t = now()
                last_heard = t
                cid, dlc, d = unpack(buf)
                frames_rx += 1
                if cid == act_id and dlc == 8:
                    w = int.from_bytes(d, "little")
                    crc_ok = a_crc(w) == (w >> (8 * a_crc_byte)) & 0xFF
                    if crc_ok and (w & a_tick_mask) == want:
                        raw = (w >> i_shift) & i_mask
                        if raw & i_sign:
                            raw -= 1 << i_len
                        i_ref = raw * i_scale
                        lat = t - t_sent
                        got = True
                        break
                    stale += 1  # an earlier tick's (too late to use), or a failed CRC
            if not got:
                missed += 1
                if now() - last_heard > silent_ns:
                    why = alive() if alive is not None else None
                    raise RigError("firmware", why or f"no frame from the drive for "
                                   f"{ack_timeout_s:g} s (tick {k})", tick=k)
            plant.step(i_ref)
            rec.tick.append(k)
            rec.pos_m.append(state.pos_m)
            rec.enc_pos_m.append(enc)
            rec.vel_m_per_s.append(state.vel_m_per_s)
            rec.current_a.append(state.current_a)
            rec.i_ref_a.append(i_ref)
            rec.force_true_n.append(plant.contact_force_n())
            rec.force_cmd_n.append(force_cmd)
            rec.mass_kg.append(plant.params.mass_kg)
            rec.in_contact.append(state.in_contact)
            rec.latency_ns.append(lat)
            rec.wall_ns.append(t_wall)
            if not math.isfinite(state.pos_m):
                raise RigError("plant", f"plant state is not finite at tick {k}", tick=k)
            if on_block is not None and (k + 1) % block_ticks == 0:
                on_block(k + 1)  # costs time: the lateness of the next tick shows it
    except RigError as e:
        error = e
    finally:
        sock.setblocking(True)
    wall = time.monotonic() - t_start
    return WallclockResult(ticks_done=len(rec), frames_tx=frames_tx, frames_rx=frames_rx,
                           stale_actuations=stale, wall_s=wall, error=error, missed=missed,
                           overruns=overruns, lateness_ns=lateness)
