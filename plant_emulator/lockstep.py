"""The lockstep tick loop over SocketCAN, in virtual time.

Per tick k the plant sends SENSOR(k, x_k), waits for the drive's ACTUATION(k, u_k) and
holds u_k over [t_k, t_k+1). Commands from the scenario timeline go out on the same
socket just before SENSOR(k), so the drive sees them in order. python-can sets the bus
up (interface, filters); on SocketCAN the per-tick path uses its raw socket directly
because python-can's per-message cost is several times the whole tick's budget. Any other
interface (or SocketCAN with ``FORCEHIL_PYCAN=1``) goes through python-can's Bus behind
PyCanSocket, the subset of the socket the loop uses, so the same loop runs on both.
"""

from __future__ import annotations

import errno
import functools
import math
import os
import socket
import struct
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, NamedTuple, ParamSpec, TypeVar

import can

from plant_emulator.errors import RigError
from plant_emulator.faults import FaultInjector, FaultStats
from plant_emulator.lockstep_c import (
    BUS_STATE,
    HANDBACK,
    IO_ERROR,
    TIMEOUT,
    CBlock,
    load_library,
)
from plant_emulator.physics import Plant
from plant_emulator.timeline import Timeline
from plant_emulator.wire import WireLayout
from protocols import drive_states, frame_id
from protocols.codec import MessageCodec
from protocols.errframes import EFF_FLAG, EFF_MASK, ERR_FLAG, RTR_FLAG, fatal_state

CAN_FRAME = struct.Struct("=IB3x8s")
CAN_FRAME_Q = struct.Struct("=IB3xQ")  # the same, payload as one little-endian integer
TX, RX = 0, 1
RCVBUF_BYTES = 8 * 1024 * 1024

DRIVE_MESSAGES = ("ACTUATION", "STATUS", "STATUS_COUNTERS", "TELEMETRY_FORCE", "TELEMETRY_CTRL")
# What the plant's socket takes in: the loop needs ACTUATION, and STATUS to wait for a
# state. Telemetry would wake the plant for nothing (under emulation a wake-up costs about a
# round trip); the recorder's own listener records every frame.
LOOP_RX_MESSAGES = ("ACTUATION", "STATUS")
STATE_NAMES = {v: k for k, v in drive_states().items()}
PYCAN_ENV = "FORCEHIL_PYCAN"  # "1": python-can's Bus on SocketCAN too (its cost measured)


class BusStateError(RigError):
    """The controller reported bus-off or error passive during the run."""

    def __init__(self, channel: str, state: str, tick: int | None = None) -> None:
        super().__init__("bus", f"CAN bus {channel}: the controller reported {state}: the "
                         "run stopped (check termination, bitrate and wiring)", tick=tick)


class BusGoneError(RigError):
    """The adapter or interface went away (unplugged, link down) during the run."""

    def __init__(self, channel: str, cause: str, tick: int | None = None) -> None:
        super().__init__("bus", f"CAN bus {channel} went away during the run ({cause}): "
                         "adapter unplugged or interface down?", tick=tick)


def _os_cause(e: BaseException) -> str:
    if isinstance(e, OSError) and e.errno:
        return f"{errno.errorcode.get(e.errno, e.errno)}: {os.strerror(e.errno)}"
    return str(e) or type(e).__name__


WAIT_SLICE_S = 0.25


class PyCanSocket:
    """The part of a raw CAN socket run_lockstep uses, over a python-can Bus: frames go
    in and out packed as struct can_frame (CAN_FRAME), identifier flags included, and a
    wait that runs out raises TimeoutError, as the socket's would."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self._timeout: float | None = None  # settimeout's
        self._rcvtimeo: float | None = None  # SO_RCVTIMEO's, for blocking waits

    def settimeout(self, t: float | None) -> None:
        self._timeout = t

    def setblocking(self, flag: bool) -> None:
        self._timeout = None if flag else 0.0

    def setsockopt(self, level: int, opt: int, value: Any) -> None:
        if level == socket.SOL_SOCKET and opt == socket.SO_RCVTIMEO:
            sec, usec = struct.unpack("@ll", value)
            self._rcvtimeo = (sec + usec / 1e6) or None

    def send(self, buf: bytes) -> int:
        cid, dlc, data = CAN_FRAME.unpack(buf)
        msg = can.Message(arbitration_id=cid & EFF_MASK, is_extended_id=bool(cid & EFF_FLAG),
                          is_remote_frame=bool(cid & RTR_FLAG), data=data[:dlc], dlc=dlc)
        try:
            self.bus.send(msg)
        except can.CanOperationError as e:
            raise _as_oserror(e) from e
        return len(buf)

    def recv(self, n: int = 16) -> bytes:
        t = self._timeout if self._timeout is not None else self._rcvtimeo
        # a long wait goes in slices: a bus closed under a waiting recv (its adapter gone)
        # is then seen within one, whatever the interface's recv does meanwhile
        end = None if t is None else time.monotonic() + t
        while True:
            wait = WAIT_SLICE_S if end is None else min(WAIT_SLICE_S,
                                                        max(0.0, end - time.monotonic()))
            try:
                msg = self.bus.recv(wait)
            except can.CanOperationError as e:
                raise _as_oserror(e) from e
            if msg is not None:
                break
            if t == 0.0:
                raise BlockingIOError
            if end is not None and time.monotonic() >= end:
                raise TimeoutError
        return CAN_FRAME.pack(message_id(msg), msg.dlc, bytes(msg.data))

    def fileno(self) -> int:
        return -1  # no C block: there is no socket


def message_id(msg: can.Message) -> int:
    """A python-can Message's identifier as SocketCAN's can_id, its flags kept (an error
    frame's is its class: no EFF flag, whatever the Message's is_extended_id says)."""
    if msg.is_error_frame:
        return ERR_FLAG | (msg.arbitration_id & EFF_MASK)
    return (msg.arbitration_id | (EFF_FLAG if msg.is_extended_id else 0)
            | (RTR_FLAG if msg.is_remote_frame else 0))


def _as_oserror(e: can.CanOperationError) -> OSError:
    code = e.error_code if isinstance(e.error_code, int) else errno.EIO
    return OSError(code, str(e))


def use_pycan(resolved_interface: str | None, force: bool | None = None) -> bool:
    """python-can's Bus per tick: off SocketCAN always, on it when forced (argument, or
    FORCEHIL_PYCAN=1)."""
    if resolved_interface != "socketcan":
        return True
    return bool(force) if force is not None else os.environ.get(PYCAN_ENV) == "1"


class Frame(NamedTuple):
    """A frame as the plant's node saw it (a tuple: cheap to make and to pickle)."""

    tick: int  # the tick during which it was sent or received (virtual time t_k)
    wall_ns: int
    can_id: int
    data: bytes
    direction: int  # TX (plant side sent it) or RX


@dataclass
class TickRecord:
    """Per-tick ground truth, columns as lists (cheap appends in the loop)."""

    tick: list[int] = field(default_factory=list)
    pos_m: list[float] = field(default_factory=list)
    enc_pos_m: list[float] = field(default_factory=list)
    vel_m_per_s: list[float] = field(default_factory=list)
    current_a: list[float] = field(default_factory=list)
    i_ref_a: list[float] = field(default_factory=list)
    force_true_n: list[float] = field(default_factory=list)
    force_cmd_n: list[float] = field(default_factory=list)
    mass_kg: list[float] = field(default_factory=list)
    in_contact: list[bool] = field(default_factory=list)
    latency_ns: list[int] = field(default_factory=list)
    drive_state: list[int] = field(default_factory=list)  # ACTUATION.state (held if none)
    # CLOCK_REALTIME (the clock of the kernel's receive timestamps) at the tick's start:
    # the recorder's bus listener places each frame in the last tick started before it
    wall_ns: list[int] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.tick)

    def append_at_rest(self, tick: int, wall_ns: int) -> None:
        """A tick of a plant at rest out of contact (benchmarks and tests of the recorder)."""
        for col in ("pos_m", "enc_pos_m", "vel_m_per_s", "current_a", "i_ref_a",
                    "force_true_n", "force_cmd_n", "mass_kg"):
            getattr(self, col).append(0.0)
        self.tick.append(tick)
        self.in_contact.append(False)
        self.latency_ns.append(0)
        self.wall_ns.append(wall_ns)


@dataclass
class LockstepResult:
    ticks_done: int
    frames_tx: int
    frames_rx: int
    stale_actuations: int  # ACTUATIONs not applied: another tick's, or a failed CRC
    wall_s: float
    error: RigError | None = None
    faults: FaultStats | None = None  # None: the scenario injected no bus faults
    c_ticks: int = 0  # ticks the C block stepped (0: all in Python, e.g. no library)


class Bus:
    """The plant's node on the drive's bus: python-can for set-up; raw I/O per tick on
    SocketCAN, python-can's Bus per tick (PyCanSocket) anywhere else."""

    def __init__(self, channel: str, node_id: int,
                 rx_messages: tuple[str, ...] = LOOP_RX_MESSAGES, *,
                 open_bus: Callable[..., can.BusABC] | None = None,
                 pycan: bool = False) -> None:
        """``rx_messages``: what the socket takes in (bench.vm_lockstep measures the cost
        of taking in every drive message instead). ``open_bus``: opens the rig's bus with
        the keyword arguments given (hil.rig.open_bus, which names the bus in its error);
        None: SocketCAN on ``channel``. ``pycan``: per-tick I/O through python-can even on
        SocketCAN."""
        self.channel = channel
        self.node_id = node_id
        self.ids = {m: frame_id(m, node_id) for m in (*DRIVE_MESSAGES, "SENSOR", "COMMAND")}
        filters = [{"can_id": self.ids[m], "can_mask": 0x7FF, "extended": False}
                   for m in rx_messages]
        try:
            if open_bus is None:
                self._bus = can.Bus(interface="socketcan", channel=channel,
                                    can_filters=filters)
            else:
                self._bus = open_bus(can_filters=filters)
        except (OSError, can.CanError) as e:
            raise RigError("bus", f"cannot open SocketCAN channel {channel!r}: {e}") from e
        raw = getattr(self._bus, "socket", None) if not pycan else None
        self.sock: socket.socket | PyCanSocket
        if isinstance(raw, socket.socket):
            self.sock = raw
            try:
                raw.setsockopt(socket.SOL_SOCKET, 33, RCVBUF_BYTES)  # SO_RCVBUFFORCE
            except OSError:
                raw.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        else:
            self.sock = PyCanSocket(self._bus)
        self.pycan = isinstance(self.sock, PyCanSocket)
        self.command = MessageCodec("COMMAND", node_id)
        self.status = MessageCodec("STATUS", node_id)
        self.cmd_seq = 0

    def close(self) -> None:
        self._bus.shutdown()

    def encode_command(self, mode: int, force_cmd_n: float, clear_fault: bool = False) -> bytes:
        self.cmd_seq = (self.cmd_seq + 1) & 0xFF
        return self.command.encode({"mode": mode, "clear_fault": int(clear_fault),
                                    "seq": self.cmd_seq, "force_cmd_n": force_cmd_n})

    def send_command(self, mode: int, force_cmd_n: float, clear_fault: bool = False) -> bytes:
        data = self.encode_command(mode, force_cmd_n, clear_fault)
        self.sock.send(CAN_FRAME.pack(self.ids["COMMAND"], len(data), data))
        return data

    def wait_status(self, want_state: int, timeout_s: float,
                    alive: Callable[[], str | None] | None = None) -> dict[str, float]:
        """Block until the drive reports ``want_state`` in STATUS; RigError otherwise."""
        deadline = time.monotonic() + timeout_s
        self.sock.settimeout(0.05)
        last: dict[str, float] | None = None
        while time.monotonic() < deadline:
            if alive is not None and (why := alive()) is not None:
                raise RigError("firmware", why)
            try:
                buf = self.sock.recv(16)
            except TimeoutError:
                continue
            cid, dlc, data = CAN_FRAME.unpack(buf)
            if cid == self.ids["STATUS"] and dlc == 8:
                last = self.status.decode(data[:dlc])
                if last["state"] == want_state:
                    return last
        seen = "no STATUS frame" if last is None else (
            f"last STATUS state {STATE_NAMES.get(int(last['state']), last['state'])}"
            f" fault 0x{int(last['fault_code']):02x}")
        raise RigError("firmware", f"drive did not report {STATE_NAMES[want_state]} within "
                       f"{timeout_s:g} s on {self.channel} ({seen})")


def _crc_note(bad_crc: int) -> str:
    """What a timeout's message adds when ACTUATIONs came but failed their CRC."""
    if not bad_crc:
        return ""
    return (f" ({bad_crc} ACTUATION frame(s) failed their E2E CRC: does the drive protect "
            "its frames as protocols/e2e.toml says?)")


def _c_block(sock: socket.socket, sensor_id: int, act_id: int) -> CBlock | None:
    lib = load_library()
    return None if lib is None else CBlock(lib, sock.fileno(), sensor_id, act_id)


_P = ParamSpec("_P")
_R = TypeVar("_R")


def _current_cpu() -> int | None:
    try:  # field 39 of /proc/self/stat, after the command's parenthesis
        return int(open("/proc/thread-self/stat").read().rsplit(")", 1)[1].split()[36])
    except (OSError, IndexError, ValueError):
        return None


LOOP_CPU_ENV = "FORCEHIL_LOOP_CPU"


@contextmanager
def sends_on_one_cpu() -> Iterator[int | None]:
    """The calling thread on one CPU until the block ends ($FORCEHIL_LOOP_CPU's, else the
    one it is on); the CPU, or None where the kernel refuses (the loop runs as before).

    vcan hands a frame to its receivers through the backlog queue of the CPU that sent it
    (netif_rx): two frames of one tick sent from two CPUs can reach the drive swapped when
    the first CPU's softirq runs late. Measured in the VM on a loaded machine: an eq. (13)
    probe's COMMAND of tick 445 reached the drive after that tick's SENSOR, and the run
    went on from another current reference. A real controller sends from one queue.

    $FORCEHIL_LOOP_CPU (a suite's parallel workers set it: 0, 1, ...) picks the CPU among
    those allowed, so that two workers' loops do not share the CPU the first happened to
    be on."""
    try:
        before = os.sched_getaffinity(0)
        want = os.environ.get(LOOP_CPU_ENV, "")
        cpu = sorted(before)[int(want) % len(before)] if want.isdigit() else _current_cpu()
        if cpu is None or cpu not in before:
            raise OSError("the current CPU is unknown")
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError):
        yield None
        return
    try:
        yield cpu
    finally:
        os.sched_setaffinity(0, before)


def _on_one_cpu(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    @functools.wraps(fn)
    def pinned(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with sends_on_one_cpu():
            return fn(*args, **kwargs)
    return pinned


@_on_one_cpu
def run_lockstep(
    bus: Bus,
    plant: Plant,
    n_ticks: int,
    timeline: Timeline,
    record: TickRecord,
    frames: list[Frame],
    *,
    ack_timeout_s: float = 2.0,
    on_block: Callable[[int], None] | None = None,
    block_ticks: int = 2000,
    alive: Callable[[], str | None] | None = None,
    stop: list[str] | None = None,
    use_c: bool = True,
) -> LockstepResult:
    """Run ``n_ticks`` lockstep ticks; fill ``record`` as it goes.

    The recorder has its own socket on the bus, so the clean path keeps no frames (only
    counts them); ``frames`` gets the frames of ticks run through the fault windows.

    A drive that stops answering ends the loop with ``result.error`` set (the data up to
    then is kept); ``alive`` is asked why, so the error can name a dead process. A
    non-empty ``stop`` (set by a signal handler) ends the loop between two ticks.
    ``use_c``: quiet ticks in C (plant_emulator.lockstep_c) where it is built; it needs
    an ``on_block`` that never blocks for long (the recorder's sender thread): the loop's
    bursts once left the drive without SENSOR past its watchdog while it fed the recorder.
    """
    sock = bus.sock
    send, recv = sock.send, sock.recv
    pack, unpack = CAN_FRAME.pack, CAN_FRAME.unpack
    qpack, qunpack = CAN_FRAME_Q.pack, CAN_FRAME_Q.unpack
    sensor_id, act_id = bus.ids["SENSOR"], bus.ids["ACTUATION"]
    wl = WireLayout.of(sensor_id, act_id)  # hot-path locals from here on
    tick_mask, pos_mask, pos_shift, pos_scale = wl.tick_mask, wl.pos_mask, wl.pos_shift, \
        wl.pos_scale
    a_tick_mask, i_shift, i_mask, i_len, i_scale, i_sign = (
        wl.a_tick_mask, wl.i_shift, wl.i_mask, wl.i_len, wl.i_scale, wl.i_sign)
    state_shift = wl.state_shift
    # E2E (protocols/e2e.toml): SENSOR gets its CRC, an ACTUATION whose CRC fails is not
    # applied (the identifier's share of each CRC is computed once)
    s_crc_byte, a_crc_byte = wl.s_crc_byte, wl.a_crc_byte
    s_crc_shift, a_crc_shift = 8 * s_crc_byte, 8 * a_crc_byte
    s_crc, a_crc = wl.s_crc, wl.a_crc
    bad_crc = 0
    perf = time.perf_counter_ns
    now_wall = time.monotonic_ns
    wall_clock = time.time_ns

    # The clean tick waits in a blocking recv with the kernel's SO_RCVTIMEO: a Python
    # socket timeout would poll() before every send and recv (twice the system calls,
    # which dominate a tick in the VM). The fault path sets Python timeouts and comes back.
    sock.settimeout(None)
    sec = int(ack_timeout_s)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO,
                    struct.pack("@ll", sec, int((ack_timeout_s - sec) * 1e6)))
    force_cmd = 0.0
    i_ref = 0.0
    frames_tx = frames_rx = stale = 0
    state = plant.state
    rec = record
    fappend = frames.append
    error: RigError | None = None
    drive_state = 0
    # Faults (plant_emulator.faults): None when the scenario has none, so the tick costs
    # one comparison more; the faulty tick runs only while a window is open or pending.
    fx = FaultInjector(timeline.fired, bus.node_id) if timeline.has_faults else None
    cmd_id = bus.ids["COMMAND"]
    maybe_timeout_s = ack_timeout_s / 5  # for an answer to a frame we corrupted ourselves
    drain_s = ack_timeout_s / 100  # the drive's reaction to a frame it does not answer

    fault_state = drive_states()["FAULT"]
    state_mask = wl.state_mask

    def is_stop(d: bytes, dlc: int) -> bool:
        """The drive's zero-current frame on entering FAULT: the amplifier applies it
        whatever its tick, as a real one applies the last reference it got."""
        return dlc == 8 and (int.from_bytes(d, "little") >> state_shift) & state_mask == fault_state

    def act_ok(d: bytes, dlc: int) -> bool:
        """An ACTUATION of the right length whose E2E CRC holds; a failed one is counted."""
        nonlocal bad_crc
        if dlc != 8:
            return False
        w = int.from_bytes(d[:8], "little")
        if a_crc(w) == (w >> a_crc_shift) & 0xFF:
            return True
        bad_crc += 1
        assert fx is not None
        fx.stats.count("ACTUATION failed its CRC")
        return False

    def bus_error(cid: int, d: bytes, k: int) -> None:
        """An error frame (SocketCAN delivers them: python-can sets CAN_RAW_ERR_FILTER):
        bus-off or error passive ends the run; the recorder records every one."""
        if (what := fatal_state(cid, d)) is not None:
            raise BusStateError(bus.channel, what, tick=k)

    def decode_act(d: bytes) -> tuple[int, float]:
        w = int.from_bytes(d, "little")
        raw = (w >> i_shift) & i_mask
        if raw & i_sign:
            raw -= 1 << i_len
        return w & a_tick_mask, raw * i_scale

    def faulty_tick(k: int, sdata: bytes, cmds: list[bytes]) -> tuple[float, int] | None:
        """One tick through the fault windows; None: no usable ACTUATION (hold)."""
        nonlocal frames_tx, frames_rx, stale
        assert fx is not None
        stop_seen = False
        fx.begin_tick(k)
        before, after = fx.due(k)
        for cid, d in fx.babble():  # the babbler is another node: not in frames_tx
            try:
                send(pack(cid, len(d), d))
            except OSError:  # a full transmit queue drops the babbler's frame, not the run
                fx.stats.count("babble dropped by a full queue")
                continue
            fappend(Frame(k, now_wall(), cid, d, TX))
        out: list[tuple[int, bytes, bool]] = [(bus.ids[m], d, True) for m, d in before]
        for c in cmds:
            out += [(cmd_id, d, clean) for d, clean in fx.outgoing(k, "COMMAND", c)]
        out += [(sensor_id, d, clean) for d, clean in fx.outgoing(k, "SENSOR", sdata)]
        out += [(bus.ids[m], d, True) for m, d in after]
        targets: list[tuple[int, bool]] = []
        for cid, d, clean in out:
            send(pack(cid, len(d), d))
            fappend(Frame(k, now_wall(), cid, d, TX))
            frames_tx += 1
            if cid == sensor_id:
                how, t = fx.classify_sensor(d, clean)
                if how != "none":
                    targets.append((t, how == "expect"))
        got: tuple[bytes, int] | None = None
        # Waits have a deadline, not a per-frame timeout: a drive that rejected our frame
        # sends its 100 ms heartbeat, which would restart a per-frame timeout forever.
        if not targets:  # nothing will answer: still take in what the drive sends (STATUS)
            deadline = time.monotonic() + drain_s
            try:
                while True:
                    rem = deadline - time.monotonic()
                    if rem <= 0:
                        break
                    sock.settimeout(rem)
                    try:
                        buf = recv(16)
                    except TimeoutError:
                        break
                    cid, dlc, d = unpack(buf)
                    frames_rx += 1
                    fappend(Frame(k, now_wall(), cid, d[:dlc], RX))
                    if cid & ERR_FLAG:
                        bus_error(cid, d[:dlc], k)
                    elif cid == act_id:
                        if act_ok(d, dlc) and is_stop(d, dlc):
                            stop_seen = True
                        else:
                            stale += 1
            finally:
                sock.settimeout(None)
        else:
            want_t, sure = targets[-1]
            wanted = {t for t, _ in targets}
            deadline = time.monotonic() + (ack_timeout_s if sure else maybe_timeout_s)
            try:
                while True:
                    rem = deadline - time.monotonic()
                    try:
                        if rem <= 0:
                            raise TimeoutError
                        sock.settimeout(rem)
                        buf = recv(16)
                    except TimeoutError:
                        if sure:
                            why = alive() if alive is not None else None
                            raise RigError("firmware", why or f"no ACTUATION for tick "
                                           f"{want_t} within {ack_timeout_s:g} s",
                                           tick=k) from None
                        break
                    cid, dlc, d = unpack(buf)
                    frames_rx += 1
                    fappend(Frame(k, now_wall(), cid, d[:dlc], RX))
                    if cid & ERR_FLAG:
                        bus_error(cid, d[:dlc], k)
                    elif cid == act_id and not act_ok(d, dlc):
                        stale += 1
                    elif cid == act_id:
                        t = int.from_bytes(d, "little") & a_tick_mask
                        if t in wanted:
                            got = (d, t)
                            if t == want_t:
                                fx.acc = t  # the drive's sequence is known again
                                break
                        elif is_stop(d, dlc):
                            stop_seen = True
                        else:
                            stale += 1
            finally:
                sock.settimeout(None)
        if got is None and stop_seen:  # the drive faulted with no SENSOR to answer
            return 0.0, fault_state
        d_got = None if got is None else got[0]
        i = fx.actuation(k, None if d_got is None else decode_act(d_got)[1], d_got, decode_act)
        if i is None:
            fx.stats.missed_actuations += 1
            return None
        if d_got is None:
            return i, drive_state
        st = (int.from_bytes(d_got, "little") >> state_shift) & state_mask
        return i, st
    # Per tick everything below runs once: locals only, bound appends, no allocations
    # beyond the frame bytes and the record's values.
    r_tick, r_pos, r_enc, r_vel, r_cur, r_iref, r_force, r_fcmd, r_mass, r_contact, r_lat, \
        r_state, r_wall = (c.append for c in (
            rec.tick, rec.pos_m, rec.enc_pos_m, rec.vel_m_per_s, rec.current_a, rec.i_ref_a,
            rec.force_true_n, rec.force_cmd_n, rec.mass_kg, rec.in_contact, rec.latency_ns,
            rec.drive_state, rec.wall_ns))
    step, idle, isfinite = plant.step, timeline.idle, math.isfinite
    enc_r = plant.params.encoder_resolution_m
    mass = plant.params.mass_kg
    next_block = block_ticks if on_block is not None else n_ticks + 1
    no_cmds: list[bytes] = []  # the clean tick's (only read)
    # Quiet ticks (no timeline action, no fault window) run in C where it is built;
    # a tick the C block hands back (a contact change, a stroke end) is stepped here.
    cb = (_c_block(sock, sensor_id, act_id)
          if fx is None and use_c and isinstance(sock, socket.socket) else None)
    t_start = time.monotonic()
    handed: tuple[float, int, int, int] | None = None  # i_ref, latency, wall, drive state
    k = c_ticks = 0
    try:
        stop = stop if stop is not None else []
        while k < n_ticks:
            if stop:
                raise RigError("hil", f"stopped by {stop[0]}", tick=k)
            if cb is not None and handed is None:
                n = min(timeline.idle_ticks(k), n_ticks - k, next_block - k, cb.cap)
                got = cb.run(plant, k, n, rec, force_cmd, mass) if n > 1 else None
                if got is not None:
                    k += got.ticks
                    c_ticks += got.ticks
                    if got.ticks:
                        drive_state = got.drive_state
                        i_ref = rec.i_ref_a[-1]
                        if not isfinite(state.pos_m):
                            raise RigError("plant", f"plant state is not finite at tick "
                                           f"{k - 1}", tick=k - 1)
                    if k == next_block and on_block is not None:
                        next_block += block_ticks
                        on_block(k)
                    if got.status == HANDBACK:
                        handed = (got.i_ref_a, got.latency_ns, got.wall_ns, got.drive_state)
                    elif got.status == TIMEOUT:
                        why = alive() if alive is not None else None
                        raise RigError("firmware", why or f"no ACTUATION for tick {k} within "
                                       f"{ack_timeout_s:g} s" + _crc_note(bad_crc + cb.bad_crc),
                                       tick=k)
                    elif got.status == IO_ERROR:
                        raise BusGoneError(bus.channel, _os_cause(OSError(got.err, "")),
                                           tick=k)
                    elif got.status == BUS_STATE:
                        cls, d1 = got.err & 0xFFFF, (got.err >> 16) & 0xFF
                        bus_error(ERR_FLAG | cls, bytes((0, d1)), k)
                    else:
                        continue
            if handed is not None:  # its I/O is done; the timeline was idle on it
                i_ref, lat, t_wall, drive_state = handed
                handed = None
                enc = round(state.pos_m / enc_r) * enc_r
            else:
                t_wall = wall_clock()
                cmds = no_cmds
                if not idle(k):
                    cmds = []
                    for a in timeline.actions(k, plant):
                        if a.kind == "fault" and fx is not None and a.fault is not None:
                            fx.start(a.fault, k)
                        elif a.kind == "command" and fx is not None and fx.busy:
                            cmds.append(bus.encode_command(a.mode, a.value, a.clear_fault))
                        elif a.kind == "command":
                            bus.send_command(a.mode, a.value, clear_fault=a.clear_fault)
                            frames_tx += 1
                        elif a.kind == "mass":
                            plant.set_mass(a.value)
                            mass = plant.params.mass_kg
                        elif a.kind == "stiffness":
                            plant.set_stiffness(a.value)
                    if timeline.ended:  # e.g. a probe that ran away: nothing more to learn
                        break
                    force_cmd = timeline.force_cmd_n
                enc = round(state.pos_m / enc_r) * enc_r  # Plant.encoder_pos_m, inlined
                word = (k & tick_mask) | ((round(enc / pos_scale) & pos_mask) << pos_shift)
                word |= s_crc(word) << s_crc_shift
                t0 = perf()
                if fx is not None and fx.busy:
                    held = faulty_tick(k, word.to_bytes(8, "little"), cmds)
                    if held is not None:
                        i_ref, drive_state = held
                else:
                    send(qpack(sensor_id, 8, word))
                    frames_tx += 1
                    want = k & a_tick_mask
                    while True:
                        try:
                            cid, dlc, w = qunpack(recv(16))
                        except (BlockingIOError, TimeoutError):  # SO_RCVTIMEO ran out
                            why = alive() if alive is not None else None
                            raise RigError(
                                "firmware",
                                why or f"no ACTUATION for tick {k} within {ack_timeout_s:g} s"
                                + _crc_note(bad_crc), tick=k) from None
                        frames_rx += 1
                        if cid == act_id and dlc == 8:
                            if a_crc(w) != (w >> a_crc_shift) & 0xFF:
                                bad_crc += 1
                                stale += 1
                                continue
                            if (w & a_tick_mask) == want:
                                raw = (w >> i_shift) & i_mask
                                if raw & i_sign:
                                    raw -= 1 << i_len
                                i_ref = raw * i_scale
                                drive_state = (w >> state_shift) & state_mask
                                break
                            stale += 1
                        elif cid & ERR_FLAG:
                            bus_error(cid, w.to_bytes(8, "little")[:dlc], k)
                lat = perf() - t0
            force = step(i_ref)
            if plant.stroke_hit:
                timeline.fired.append((k, "stroke_end", f"hard stop at {plant.stroke_hit}"))
                plant.stroke_hit = ""
            pos = state.pos_m
            r_tick(k)
            r_pos(pos)
            r_enc(enc)
            r_vel(state.vel_m_per_s)
            r_cur(state.current_a)
            r_iref(i_ref)
            r_force(force)
            r_fcmd(force_cmd)
            r_mass(mass)
            r_contact(state.in_contact)
            r_lat(lat)
            r_state(drive_state)
            r_wall(t_wall)
            if not isfinite(pos):
                raise RigError("plant", f"plant state is not finite at tick {k}", tick=k)
            k += 1
            if k == next_block and on_block is not None:
                next_block += block_ticks
                on_block(k)
    except RigError as e:
        error = e
    except OSError as e:  # the adapter went away (ENETDOWN, ENODEV; python-can's errors)
        error = BusGoneError(bus.channel, _os_cause(e), tick=k)
    finally:
        sock.settimeout(ack_timeout_s)  # what callers before this loop left it at
    if cb is not None:
        frames_tx += cb.frames_tx
        frames_rx += cb.frames_rx
        stale += cb.stale
    wall = time.monotonic() - t_start
    return LockstepResult(ticks_done=len(rec), frames_tx=frames_tx, frames_rx=frames_rx,
                          stale_actuations=stale, wall_s=wall, error=error,
                          faults=None if fx is None else fx.stats, c_ticks=c_ticks)


def drain(bus: Bus, frames: list[Frame], tick: int, quiet_s: float = 0.05,
          max_s: float = 1.0) -> tuple[int, int]:
    """Receive what the drive still sends (telemetry of the last tick, STATUS); the number
    of frames and the CLOCK_REALTIME before the last, quiet wait: every frame the kernel
    received before it has been read (one received later may not have been)."""
    bus.sock.settimeout(quiet_s)
    n = 0
    deadline = time.monotonic() + max_s
    while True:
        quiet_from = time.time_ns()
        if time.monotonic() >= deadline:
            break
        try:
            buf = bus.sock.recv(16)
        except TimeoutError:
            break
        cid, dlc, d = CAN_FRAME.unpack(buf)
        frames.append(Frame(tick, time.monotonic_ns(), cid, d[:dlc], RX))
        n += 1
    return n, quiet_from
