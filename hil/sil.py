"""Software-in-the-loop: the firmware's control core, in process, against the same plant.

The core is built as a shared library (firmware_c/sil, CMake target forcehil_core_shared)
and driven through ctypes. Same scenario, plant (plant_emulator.physics.Plant, its exact
Phi matrices), Timeline, specs and trace topics as a HIL run; what is not there is CAN.
For speed, sil_run_block steps plant and core in C for every tick between two timeline
actions; a tick whose step changes the contact mode is handed back to the Python plant,
which locates the switch exactly. The frames a bus would have carried are synthesized
with the DBC's scales, so /can/<bus>/frames and the decoded topics look the same.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from hil.columns import Columns, chunks, for_run
from hil.errors import EnvironmentProblemError, RunError, ScenarioError
from hil.firmware import BUILD_DIR, TRACE_WRITER_TARGET, cmake_build
from hil.outcome import RunOutcome, RunRecord, plant_warnings, run_metadata
from hil.recorder import RunRecorder
from hil.recorder.writer import FrameBlock, rows_of
from hil.scenario import Scenario
from hil.signals import run_signals
from hil.specs import EvalContext, Measurement, evaluate_all
from plant_emulator.errors import PlantError
from plant_emulator.lockstep import RX, TX, TickRecord
from plant_emulator.physics import Plant
from plant_emulator.timeline import Timeline
from protocols import drive_states, frame_id, load_params, tick_mask
from protocols.codec import MessageCodec
from protocols.e2e import crc_state, crc_table, load_e2e

if TYPE_CHECKING:
    from hil.live import LiveServer

LIB_NAME = "libforcehil_sil.so"
SIL_TARGET = "forcehil_core_shared"
ABI_VERSION = 2
COLUMNS_DIR = ".columns"  # in the run folder, while the run lasts
# the anonymous memory (RssAnon) a run without trace takes, whatever its duration: the
# interpreter with numpy, scipy and the library, and a few chunks of hil.columns
RUN_ANON_MEMORY_MB = 200  # measured: 40 MB at 10 s, 64 MB at 600 s and at 3600 s
NCOLS = 12
POS, ENC, VEL, CUR, IREF, FTRUE, CONTACT, FHAT, DHAT, AREF, EXEC_US, STATE = range(NCOLS)
TICK_MASK = tick_mask()
IDLE, ENABLED, FAULT = (drive_states()[s] for s in ("IDLE", "ENABLED", "FAULT"))


class SilPlant(ctypes.Structure):
    """Mirror of struct sil_plant (firmware_c/sil/sil.h); size checked at load."""

    _fields_: ClassVar[list[tuple[str, Any]]] = [("phi", ctypes.c_double * 6 * 4 * 2),
                ("pos_m", ctypes.c_double), ("vel_m_per_s", ctypes.c_double),
                ("current_a", ctypes.c_double), ("deflection_m", ctypes.c_double),
                ("in_contact", ctypes.c_int32), ("stroke_violation", ctypes.c_int32),
                ("contact_pos_m", ctypes.c_double), ("stiffness", ctypes.c_double),
                ("damping", ctypes.c_double), ("current_limit_a", ctypes.c_double),
                ("encoder_resolution_m", ctypes.c_double), ("stroke_min_m", ctypes.c_double),
                ("stroke_max_m", ctypes.c_double)]


_LIB: ctypes.CDLL | None = None
_BLAS_SET = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
             "openblas_set_num_threads64_", "openblas_set_num_threads")


def single_thread_blas() -> list[str]:
    """One BLAS thread in this process. A SIL run's only linear algebra is the plant's
    two 6x6 matrix exponentials, which OpenBLAS hands to its worker threads: on a loaded
    2-core machine each expm then costs 10-16 ms instead of 50 us (the whole rest of a
    Table 1 run is ~2 ms). The thread count is read when OpenBLAS loads, so the
    environment variable is too late here; the libraries numpy and scipy loaded are
    found in /proc/self/maps and told directly. Returns the libraries it set."""
    done: list[str] = []
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return done
    libs = sorted({ln.split()[-1] for ln in maps.splitlines()
                   if "openblas" in ln and ln.split()[-1].endswith(".so")})
    for path in libs:
        try:
            blas = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in _BLAS_SET:
            fn = getattr(blas, sym, None)
            if fn is not None:
                fn.argtypes = [ctypes.c_int]
                fn(1)
                done.append(Path(path).name)
                break
    return done


def library_path(build: bool = True) -> Path:
    """$FORCEHIL_SIL_LIB, or the project's build of the SIL library (built if needed)."""
    env = os.environ.get("FORCEHIL_SIL_LIB")
    if env:
        return Path(env)
    lib = BUILD_DIR / LIB_NAME
    if build and os.environ.get("FORCEHIL_IN_VM") != "1":
        try:
            # the trace writer's library too: a traced run loads it next
            cmake_build(BUILD_DIR, (SIL_TARGET, TRACE_WRITER_TARGET),
                        what="SIL and trace writer libraries")
        except EnvironmentProblemError:
            if not lib.exists():
                raise
    if not lib.exists():
        raise EnvironmentProblemError(f"SIL library not built: {lib} is missing "
                                      "(run `make firmware`)")
    return lib


def load_library() -> ctypes.CDLL:
    global _LIB
    if _LIB is not None:
        return _LIB
    lib = ctypes.CDLL(str(library_path()))
    vp, dp, i32p = ctypes.c_void_p, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int32)
    lib.sil_create.restype = vp
    lib.sil_destroy.argtypes = [vp]
    lib.sil_init.argtypes = [vp, dp, ctypes.c_int]
    lib.sil_problem.argtypes = [vp]
    lib.sil_problem.restype = ctypes.c_char_p
    lib.sil_reset.argtypes = [vp]
    lib.sil_command.argtypes = [vp, ctypes.c_int, ctypes.c_int, ctypes.c_int32]
    lib.sil_state.argtypes = [vp]
    lib.sil_sensor.argtypes = [vp, ctypes.c_int64, ctypes.POINTER(ctypes.c_float)]
    lib.sil_sensor.restype = ctypes.c_int32
    lib.sil_run_block.argtypes = [vp, ctypes.POINTER(SilPlant), ctypes.c_int, dp, ctypes.c_int,
                                  ctypes.c_int, i32p]
    if lib.sil_abi_version() != ABI_VERSION or lib.sil_plant_size() != ctypes.sizeof(SilPlant):
        raise EnvironmentProblemError(f"{LIB_NAME}: ABI mismatch (rebuild: `make firmware`)")
    single_thread_blas()
    _LIB = lib
    return lib


_NAMES: list[str] = []


def _param_names() -> list[str]:
    if not _NAMES:  # parsing params.toml costs more than a whole SIL run
        _NAMES.extend(load_params())
    return _NAMES


class SilCore:
    """One instance of the drive's control core (create/init/command/step/reset)."""

    def __init__(self, firmware: dict[str, float]) -> None:
        self.lib = load_library()
        self.h = self.lib.sil_create()
        if not self.h:
            raise MemoryError("sil_create")
        names = _param_names()  # protocols/params.toml order, as the C table
        arr = (ctypes.c_double * len(names))(*[float(firmware[n]) for n in names])
        if self.lib.sil_init(self.h, arr, len(names)) != 0:
            why = self.lib.sil_problem(self.h)
            raise PlantError(f"firmware parameters refused by the core: "
                             f"{(why or b'invalid').decode()}")

    def __del__(self) -> None:
        h = getattr(self, "h", None)
        if h:
            self.lib.sil_destroy(h)
            self.h = None

    def command(self, mode: int, clear_fault: bool, force_raw: int) -> None:
        self.lib.sil_command(self.h, mode, int(clear_fault), force_raw)

    def state(self) -> int:
        return int(self.lib.sil_state(self.h))

    def reset(self) -> None:
        self.lib.sil_reset(self.h)

    def step(self, pos_raw: int) -> tuple[int, tuple[float, float, float, float]]:
        """One SENSOR -> (ACTUATION raw count, telemetry)."""
        t = (ctypes.c_float * 4)()
        raw = self.lib.sil_sensor(self.h, pos_raw, t)
        return int(raw), (t[0], t[1], t[2], t[3])


def _load_plant(cp: SilPlant, plant: Plant) -> None:
    p = plant.params
    for m in (0, 1):
        phi = plant._modes[bool(m)].phi
        for i in range(4):
            for j in range(6):
                cp.phi[m][i][j] = phi[i][j]
    cp.contact_pos_m, cp.stiffness = p.contact_pos_m, p.env_stiffness_n_per_m
    cp.damping, cp.current_limit_a = p.env_damping_n_s_per_m, p.amp_current_limit_a
    cp.encoder_resolution_m = p.encoder_resolution_m
    cp.stroke_min_m, cp.stroke_max_m = p.stroke_min_m, p.stroke_max_m
    _to_c(cp, plant)


def _to_c(cp: SilPlant, plant: Plant) -> None:
    s = plant.state
    cp.pos_m, cp.vel_m_per_s, cp.current_a = s.pos_m, s.vel_m_per_s, s.current_a
    cp.deflection_m, cp.in_contact = s.deflection_m, int(s.in_contact)
    cp.stroke_violation = int(plant.stroke_violation)


def _from_c(cp: SilPlant, plant: Plant) -> None:
    s = plant.state
    s.pos_m, s.vel_m_per_s, s.current_a = cp.pos_m, cp.vel_m_per_s, cp.current_a
    s.deflection_m, s.in_contact = cp.deflection_m, bool(cp.in_contact)
    plant.stroke_violation = bool(cp.stroke_violation)


def _idle_until(tl: Timeline, k: int, n: int) -> int:
    """First tick j > k at which the timeline is not idle (or n). idle(j) only turns
    false as j grows (the next timed event), so a binary search finds it."""
    if k + 1 >= n or not tl.idle(k + 1):
        return min(k + 1, n)
    lo, hi = k + 1, n  # idle(lo) holds; find the first j in (lo, n) that is not idle
    if tl.idle(n - 1):
        return n
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if tl.idle(mid):
            lo = mid
        else:
            hi = mid
    return hi


@dataclass
class Command:
    tick: int
    mode: int
    clear_fault: bool
    force_cmd_n: float
    data: bytes
    state_after: int


@dataclass
class SilResult:
    n_ticks: int
    cols: np.ndarray  # (NCOLS, n_ticks)
    force_cmd_n: np.ndarray
    mass_kg: np.ndarray
    commands: list[Command]
    fired: list[tuple[int, str, str]]
    stroke_violation: bool
    loop_wall_s: float
    blocks: int
    python_steps: int
    error: str | None = None
    plant: Plant | None = None  # at the end: stroke_hits, saturated_ticks as in lockstep
    ended: bool = False  # an `end` event stopped the run before n_ticks_planned
    _records: dict[Columns, TickRecord] = field(default_factory=dict, repr=False)

    @property
    def last_state(self) -> int:
        return int(self.cols[STATE, -1]) if self.n_ticks else IDLE

    def record(self, columns: Columns | None = None) -> TickRecord:
        """The per-tick ground truth as the lockstep loop records it (numpy columns; the
        derived ones in ``columns``, in memory by default)."""
        if columns is not None and columns in self._records:  # made once in files
            return self._records[columns]
        c = self.cols
        n = self.n_ticks
        cols = columns or Columns()
        rec = TickRecord(tick=cols.fill(n, np.int64, lambda s: np.arange(s.start, s.stop)),  # type: ignore[arg-type]
                         pos_m=c[POS], enc_pos_m=c[ENC],  # type: ignore[arg-type]
                         vel_m_per_s=c[VEL], current_a=c[CUR], i_ref_a=c[IREF],  # type: ignore[arg-type]
                         force_true_n=c[FTRUE], force_cmd_n=self.force_cmd_n,  # type: ignore[arg-type]
                         mass_kg=self.mass_kg,  # type: ignore[arg-type]
                         in_contact=cols.fill(n, bool, lambda s: c[CONTACT][s] != 0),  # type: ignore[arg-type]
                         latency_ns=cols.zeros(n, np.int64),  # type: ignore[arg-type]
                         drive_state=cols.fill(n, np.int64, lambda s: c[STATE][s]))  # type: ignore[arg-type]
        if columns is not None:
            self._records[columns] = rec
        return rec


def simulate(scn: Scenario, columns: Columns | None = None) -> SilResult:
    """Run ``scn`` through the C core and the plant; no trace, no specs. The per-tick
    columns go to ``columns`` (in memory by default)."""
    lib = load_library()
    tl = scn.timeline()
    if tl.has_faults:
        kinds = sorted({e.kind for e in tl.events if e.fault is not None})
        raise ScenarioError(scn.path, "events", f"bus faults ({', '.join(kinds)}) need a "
                            "bus: SIL has none; run this scenario in lockstep (hil run)")
    core = SilCore(scn.firmware)
    plant = Plant(scn.plant_params(), scn.period_s)
    n = scn.n_ticks
    store = columns or Columns()
    cols = store.zeros((NCOLS, n))
    fcmd = store.zeros(n)
    mass = store.zeros(n)
    cp = SilPlant()
    _load_plant(cp, plant)
    out_ptr = cols.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    pending = ctypes.c_int32(0)
    command = MessageCodec("COMMAND", scn.node_id)
    fc = command.signal("force_cmd_n")
    seq = 0
    commands: list[Command] = []
    force_cmd = 0.0
    blocks = py_steps = 0
    k = 0
    t0 = time.perf_counter()
    cref = ctypes.byref(cp)
    pref = ctypes.byref(pending)
    while k < n:
        if not tl.idle(k):
            _from_c(cp, plant)
            rebuilt = False
            for a in tl.actions(k, plant):
                if a.kind == "command":
                    seq = (seq + 1) & 0xFF
                    data = command.encode({"mode": a.mode, "clear_fault": int(a.clear_fault),
                                           "seq": seq, "force_cmd_n": a.value})
                    core.command(a.mode, a.clear_fault, round(a.value / fc.scale))
                    commands.append(Command(k, a.mode, a.clear_fault, a.value, data,
                                            core.state()))
                elif a.kind == "mass":
                    plant.set_mass(a.value)
                    rebuilt = True
                elif a.kind == "stiffness":
                    plant.set_stiffness(a.value)
                    rebuilt = True
            if tl.ended:  # as in lockstep: the run stops before this tick
                break
            if rebuilt:
                _load_plant(cp, plant)
            force_cmd = tl.force_cmd_n
        end = _idle_until(tl, k, n)
        want = end - k
        done = lib.sil_run_block(core.h, cref, want, out_ptr, n, k, pref)
        blocks += 1
        fcmd[k:k + done] = force_cmd
        mass[k:k + done] = plant.params.mass_kg
        k += done
        if done and plant._at_stop:
            plant._at_stop = False  # C steps only ticks inside the stroke: off the stop
        if done < want:  # a contact change or a stroke end in tick k: the exact plant
            _from_c(cp, plant)
            plant.step(pending.value * 1e-07)
            s = plant.state
            cols[POS, k], cols[VEL, k], cols[CUR, k] = s.pos_m, s.vel_m_per_s, s.current_a
            cols[FTRUE, k], cols[CONTACT, k] = plant.contact_force_n(), float(s.in_contact)
            fcmd[k], mass[k] = force_cmd, plant.params.mass_kg
            if plant.stroke_hit:  # the lockstep loop's event for it
                tl.fired.append((k, "stroke_end", f"hard stop at {plant.stroke_hit}"))
                plant.stroke_hit = ""
            _to_c(cp, plant)
            py_steps += 1
            k += 1
        if not np.isfinite(cp.pos_m):
            break
    wall = time.perf_counter() - t0
    _from_c(cp, plant)
    # the amplifier's clamp, counted as the Python plant counts it (u != i_ref)
    plant.saturated_ticks = sum(int(np.count_nonzero(np.abs(cols[IREF, s])
                                                     > plant.params.amp_current_limit_a))
                                for s in chunks(k))
    error = None if np.isfinite(cp.pos_m) else f"plant state is not finite at tick {k}"
    if k < n:
        cols, fcmd, mass = cols[:, :k], fcmd[:k], mass[:k]
    return SilResult(k, cols, fcmd, mass, commands, tl.fired, bool(cp.stroke_violation), wall,
                     blocks, py_steps, error, plant, tl.ended)


def _quantize(values: np.ndarray, scale: float) -> np.ndarray:
    """What the wire carries: the firmware rounds value / scale in float."""
    raw = np.rint(values.astype(np.float32) / np.float32(scale)).astype(np.int64)
    return raw * scale


TELEMETRY_SIGNALS = {"force_hat_n": (FHAT, "TELEMETRY_FORCE"),
                     "dist_hat_n": (DHAT, "TELEMETRY_FORCE"),
                     "acc_ref_m_per_s2": (AREF, "TELEMETRY_CTRL"),
                     "exec_time_us": (EXEC_US, "TELEMETRY_CTRL")}


def telemetry_decimation(scn: Scenario) -> int:
    return max(1, int(scn.firmware.get("telemetry_decimation", 1)))


def telemetry_ticks(scn: Scenario, n: int) -> np.ndarray:
    return np.arange(0, n, telemetry_decimation(scn))


def signals(scn: Scenario, res: SilResult, columns: Columns | None = None) -> Any:
    """hil.signals.run_signals on the SIL record, plus the telemetry as decoded."""
    cols = columns or Columns()
    sig = run_signals(scn.period_s, res.record(cols), {}, cols)
    dec = telemetry_decimation(scn)  # telemetry_ticks(), made a chunk at a time
    ticks = cols.fill(len(range(0, res.n_ticks, dec)), np.int64,
                      lambda s: np.arange(s.start, s.stop) * dec)
    for name, (col, msg) in TELEMETRY_SIGNALS.items():
        scale = MessageCodec(msg).signal(name).scale
        sig.put(name, ticks, cols.fill(len(ticks), float, lambda s, col=col, scale=scale:
                                       _quantize(res.cols[col][ticks[s]], scale)))
    return sig


def measure(scn: Scenario, res: SilResult, prediction: dict[str, Any] | None,
            columns: Columns | None = None) -> list[Measurement]:
    return evaluate_all(scn, signals(scn, res, columns), EvalContext(prediction=prediction))


# -- frames as the bus would have carried them ---------------------------------------
def _pack(codec: MessageCodec, values: dict[str, np.ndarray]) -> np.ndarray:
    """Vectorized MessageCodec.encode for 8-byte little-endian integer messages: the
    frames' data as rows of 8 bytes."""
    n = len(next(iter(values.values())))
    word = np.zeros(n, dtype=np.uint64)
    for s in codec.signals:
        v = values.get(s.name)
        if v is None:
            continue
        v = np.asarray(v)
        if s.is_int and v.dtype.kind in "biu":  # (v - 0) / 1 is v: no float round trip
            raw = v.astype(np.int64)
        else:
            raw = np.rint((v.astype(float) - s.offset) / s.scale).astype(np.int64)
        word |= (raw.astype(np.uint64) & np.uint64(s.mask)) << np.uint64(s.start)
    out = word.astype("<u8").view(np.uint8).reshape(n, 8)
    if codec.e2e is not None:  # the E2E CRC, as MessageCodec.encode sets it
        table = np.asarray(crc_table(), dtype=np.uint8)
        reg = np.full(n, crc_state(codec.can_id), dtype=np.uint8)
        by_byte = np.ascontiguousarray(out.T)  # a byte of every frame at a time, in a row
        for i in range(codec.length):
            if i != codec.e2e.crc_byte:
                reg = table.take(reg ^ by_byte[i])
        reg ^= np.uint8(load_e2e()["crc"]["xorout"])
        out[:, codec.e2e.crc_byte] |= reg
    return out


# a frame's place among those of its tick, in the order a lockstep run sees them
P_CMD, P_SENSOR, P_ACT, P_FAULT, P_TF, P_TC, P_PERIODIC = range(7)


def synth_frames(scn: Scenario, res: SilResult, wall0_ns: int) -> FrameBlock:
    """The frames of the whole run in one block (synth_frame_blocks, joined)."""
    blocks = [b for _, _, b in synth_frame_blocks(scn, res, wall0_ns)]
    return FrameBlock(*(np.concatenate([getattr(b, f.name) for b in blocks])
                        for f in dataclasses.fields(FrameBlock)))


def synth_frame_blocks(scn: Scenario, res: SilResult, wall0_ns: int
                       ) -> Iterator[tuple[int, int, FrameBlock]]:
    """SENSOR, ACTUATION, TELEMETRY_*, STATUS(_COUNTERS) and COMMAND frames, per tick in
    the order a lockstep run sees them; wall time is virtual time from the run's start.
    A block (a, b, frames) per chunk of ticks [a, b) (TRACE_CHUNK_TICKS), so that a long run's
    frames are never all in memory; the last block holds the run's end at tick n.

    The per-tick frames are columns; the rare ones (commands, STATUS) are made one by one
    and merged in by (tick, place in the tick)."""
    node = scn.node_id
    n = res.n_ticks
    ids = {m: frame_id(m, node) for m in ("COMMAND", "SENSOR", "ACTUATION", "STATUS",
                                         "STATUS_COUNTERS", "TELEMETRY_FORCE",
                                         "TELEMETRY_CTRL")}
    c = res.cols
    s_codec, a_codec = MessageCodec("SENSOR", node), MessageCodec("ACTUATION", node)
    tf_codec, tc_codec = MessageCodec("TELEMETRY_FORCE"), MessageCodec("TELEMETRY_CTRL")
    status_codec, counters_codec = MessageCodec("STATUS"), MessageCodec("STATUS_COUNTERS")
    counters = counters_codec.encode({"late": 0, "missing": 0, "malformed": 0})  # SIL has none
    i_sat = float(scn.firmware["i_max_a"]) - 1e-7
    version = _fw_version()
    heartbeat = [0]
    sdec = max(1, int(scn.firmware.get("status_decimation", 100)))
    tdec = telemetry_decimation(scn)
    by_tick: dict[int, list[Command]] = {}
    for cmd in res.commands:
        by_tick.setdefault(cmd.tick, []).append(cmd)
    spans = chunks(n, trace=True) or [slice(0, 0)]
    for span in spans:
        a, b = span.start, span.stop
        rare: list[tuple[int, int, int, bytes, int]] = []  # tick, place, id, data, direction

        def status(st: int, tick: int, k: int, place: int,
                   rare: list[tuple[int, int, int, bytes, int]] = rare) -> None:
            d = status_codec.encode({"state": st, "fault_code": 0x20 if st == FAULT else 0,
                                     "fw_major": version[0], "fw_minor": version[1],
                                     "fw_patch": version[2], "heartbeat": heartbeat[0] & 0xFF,
                                     "tick_lo": tick & 0xFFFF})
            heartbeat[0] += 1
            rare.append((k, place, ids["STATUS"], d, RX))
            rare.append((k, place, ids["STATUS_COUNTERS"], counters, RX))

        ticks = np.arange(a, b)
        pos_raw_m = np.rint(c[ENC, a:b] / 1e-11) * 1e-11
        sensor = _pack(s_codec, {"tick": ticks & TICK_MASK, "pos_m": pos_raw_m})
        state = c[STATE, a:b].astype(np.int64)  # as each ACTUATION carried it
        i_ref = c[IREF, a:b]
        act = _pack(a_codec, {
            "tick": ticks & TICK_MASK, "i_ref_a": i_ref,
            "saturated": (np.abs(i_ref) >= i_sat) & (state == ENABLED), "state": state})
        tel = np.arange(-(-a // tdec) * tdec, b, tdec)
        tf = _pack(tf_codec, {"tick_lo": tel & 0xFFFF, "force_hat_n": c[FHAT][tel],
                              "dist_hat_n": c[DHAT][tel]})
        tc = _pack(tc_codec, {"tick_lo": tel & 0xFFFF, "acc_ref_m_per_s2": c[AREF][tel],
                              "exec_time_us": np.clip(c[EXEC_US][tel], 0, 655.35)})
        # after every tick the last state told is that tick's state, so only ticks with
        # a command, a change of state or a periodic STATUS make rare frames
        before = int(c[STATE, a - 1]) if a > 0 else IDLE
        changed = a + np.flatnonzero(state != np.concatenate([[before], state[:-1]]))
        busy = sorted({*(k for k in by_tick if a <= k < b or k == b == n), *changed.tolist(),
                       *range(-(-a // sdec) * sdec, b, sdec)})
        last_state = IDLE
        for k in busy:
            if k > 0:
                last_state = int(c[STATE, k - 1])
            for cmd in by_tick.get(k, ()):
                rare.append((k, P_CMD, ids["COMMAND"], cmd.data, TX))
                if cmd.state_after != last_state:
                    status(cmd.state_after, k - 1, k, P_CMD)
                last_state = cmd.state_after
            st_k = int(state[k - a])
            if st_k != last_state:  # a fault inside the tick: the drive says so at once
                status(st_k, k, k, P_FAULT)
            if k % sdec == 0:
                status(st_k, k, k, P_PERIODIC)
        if b == n:  # the end of a run: the host disables, the drive reports IDLE
            last_state = int(c[STATE, n - 1]) if n else IDLE
            rare.append((n, P_CMD, ids["COMMAND"], MessageCodec("COMMAND", node).encode(
                {"mode": 0, "clear_fault": 0, "seq": (len(res.commands) + 1) & 0xFF,
                 "force_cmd_n": 0.0}), TX))
            if last_state == ENABLED:
                status(IDLE, n - 1, n, P_CMD)
        yield a, b, _merge_frames(scn, wall0_ns, rare, [
            (ticks, P_SENSOR, s_codec.can_id, sensor, TX),
            (ticks, P_ACT, a_codec.can_id, act, RX),
            (tel, P_TF, ids["TELEMETRY_FORCE"], tf, RX),
            (tel, P_TC, ids["TELEMETRY_CTRL"], tc, RX)])


def _merge_frames(scn: Scenario, wall0_ns: int, rare: list[tuple[int, int, int, bytes, int]],
                  parts: list[tuple[np.ndarray, int, int, np.ndarray, int]]) -> FrameBlock:
    """The per-tick columns and the rare frames in one block, by (tick, place)."""
    lens = [len(p[0]) for p in parts] + [len(rare)]
    k_all = np.concatenate([p[0] for p in parts] + [np.array([r[0] for r in rare],
                                                             dtype=np.int64)])
    place = np.repeat(np.array([p[1] for p in parts] + [0]), lens)
    place[len(place) - len(rare):] = [r[1] for r in rare]
    cid = np.repeat(np.array([p[2] for p in parts] + [0], np.int64), lens)
    cid[len(cid) - len(rare):] = [r[2] for r in rare]
    dlc = np.repeat(np.array([8] * len(parts) + [0], np.int64), lens)
    dlc[len(dlc) - len(rare):] = [len(r[3]) for r in rare]
    direction = np.repeat(np.array([p[4] for p in parts] + [0], np.uint8), lens)
    direction[len(direction) - len(rare):] = [r[4] for r in rare]
    # the data as one 8-byte word a frame: moved by one index each, not eight
    data = np.concatenate([p[3].view("<u8").reshape(-1) for p in parts] + [np.frombuffer(
        b"".join(r[3].ljust(8, b"\0") for r in rare), "<u8")])
    # by tick, then place (< 8); stable: the rare ones of one place keep their order
    order = np.argsort(k_all * 8 + place, kind="stable")
    k_all = k_all[order]
    wall = wall0_ns + np.rint(k_all * (scn.period_s * 1e9)).astype(np.int64)
    return FrameBlock(k_all, wall, cid[order], dlc[order],
                      data[order].view(np.uint8).reshape(-1, 8), direction[order])


def _fw_version() -> tuple[int, int, int]:
    """The firmware version the CMake build was configured with (default 1.0.0)."""
    cache = BUILD_DIR / "CMakeCache.txt"
    try:
        for line in cache.read_text().splitlines():
            if line.startswith("FORCEHIL_FW_VERSION:"):
                a, b, c = line.split("=", 1)[1].split(".")
                return int(a), int(b), int(c)
    except (OSError, ValueError):
        pass
    return 1, 0, 0


@dataclass
class SilOutcome:
    outcome: RunOutcome
    result: SilResult | None
    timings: dict[str, float] = field(default_factory=dict)


def run_sil(scn: Scenario, out_dir: Path, *, trace: bool = True,
            prediction: dict[str, Any] | None = None,
            live: LiveServer | None = None) -> SilOutcome:
    """One SIL run: summary.json (and trace.mcap) like hil.run.run_scenario writes."""
    out_dir.mkdir(parents=True, exist_ok=True)
    # a long run's per-tick columns in files of the run folder, so that the run's own
    # memory does not grow with its duration (hil.columns); removed when the run is done
    columns = for_run(out_dir / COLUMNS_DIR, scn.n_ticks)
    try:
        return _run_sil(scn, out_dir, columns, trace, prediction, live)
    finally:
        columns.remove()


def _run_sil(scn: Scenario, out_dir: Path, columns: Columns, trace: bool,
             prediction: dict[str, Any] | None, live: LiveServer | None) -> SilOutcome:
    from hil import predictions

    t_wall0 = time.monotonic()
    wall0_ns = time.time_ns()  # publish times on CLOCK_REALTIME, as a HIL run's
    lib = library_path(build=False) if _LIB is not None else library_path()
    version = ".".join(map(str, _fw_version()))
    metadata = run_metadata(scn, mode="sil", firmware=str(lib), channel="sil", in_vm=False,
                            firmware_version=version)
    error: RunError | None = None
    res: SilResult | None = None
    measurements: list[Measurement] = []
    timings: dict[str, float] = {}
    try:
        res = simulate(scn, columns)
        timings["loop_s"] = res.loop_wall_s
        if res.error:
            error = RunError("plant", res.error, res.n_ticks * scn.period_s)
    except PlantError as e:
        error = RunError("plant", str(e))

    def judge() -> None:
        t1 = time.monotonic()
        if error is None and res is not None:
            pred = prediction if prediction is not None else predictions.prepare(scn, out_dir)
            measurements.extend(measure(scn, res, pred, columns))
        timings["specs_s"] = time.monotonic() - t1

    n_dir = {TX: 0, RX: 0}  # the frames written, by direction
    counts: dict[str, int] | None = None
    if not trace or res is None:
        judge()
    else:
        t2 = time.monotonic()
        rec = RunRecorder(out_dir / "trace.mcap", bus="sil", node_id=scn.node_id,
                          period_s=scn.period_s, metadata=metadata, origin_ns=wall0_ns,
                          attachments={scn.path.name: scn.source},
                          tap=None if live is None else live.tap(scn.name),
                          keep_telemetry=False)
        rec.log(0.0, "info", f"sil run {scn.name}: {scn.n_ticks} ticks of "
                f"{scn.period_s * 1e6:g} us, core {version}")
        tr = res.record(columns)
        for tick, kind, label in res.fired:  # merged with the ticks by time
            rec.event(tick * scn.period_s, kind, label)
        for a, b, frames in synth_frame_blocks(scn, res, wall0_ns):
            rec.write_block(frames, rows_of(tr, a, b))
            for d in n_dir:
                n_dir[d] += int(np.count_nonzero(frames.direction == d))
        for w in scn.notes + plant_warnings(res.plant):
            rec.log(scn.duration_s, "warning", w)
        if res.ended:
            rec.log(res.n_ticks * scn.period_s, "info", f"an end event ended the run after "
                    f"{res.n_ticks} of {scn.n_ticks} ticks")
        # the specs are judged while the writer's thread compresses the last chunks
        t_specs = time.monotonic()
        judge()
        t2 += time.monotonic() - t_specs
        if error is None:
            rec.verdicts(scn.duration_s, [m.to_dict() for m in measurements])
        else:
            rec.log(res.n_ticks * scn.period_s, "error", str(error))
        counts = rec.finish().counts
        if rec.tap is not None:
            rec.tap.close()
        timings["trace_s"] = time.monotonic() - t2
    n_done = 0 if res is None else res.n_ticks
    metrics: dict[str, Any] = {
        "ticks": n_done, "ticks_planned": scn.n_ticks, "wall_s": time.monotonic() - t_wall0,
        "trace_messages": None if counts is None else sum(counts.values()),
        "loop_wall_s": None if res is None else res.loop_wall_s,
        "ticks_per_s": None if res is None or res.loop_wall_s <= 0
        else n_done / res.loop_wall_s,
        # simulated / wall seconds of the whole run (set-up, loop, specs, trace); the C
        # loop's own figure is loop_realtime_factor
        "realtime_factor": None if res is None
        else n_done * scn.period_s / (time.monotonic() - t_wall0),
        "loop_realtime_factor": None if res is None or res.loop_wall_s <= 0
        else n_done * scn.period_s / res.loop_wall_s,
        "frames_tx": n_dir[TX],
        "frames_rx": n_dir[RX],
        "stale_actuations": 0,
        "drive_counters": {"late": 0, "missing": 0, "malformed": 0},
        "drive_last_state": "FAULT" if res is not None and res.last_state == FAULT
        else "IDLE",  # the host disables at the end: FAULT stays, the rest is IDLE
        "sil_blocks": None if res is None else res.blocks,
        "sil_python_steps": None if res is None else res.python_steps,
        "timings_s": timings,
    }
    outcome = RunRecord(scn, out_dir, "sil", metadata, error, measurements, metrics,
                        None if res is None else res.plant,
                        out_dir / "trace.mcap" if trace else None,
                        extra={"trace_counts": counts}).write()
    return SilOutcome(outcome, res, timings)
