"""One HIL run: firmware process + plant emulator + recorder, over one SocketCAN channel."""

from __future__ import annotations

import bisect
import contextlib
import os
import signal
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from hil import predictions
from hil.errors import RunError
from hil.firmware import FirmwareProcess, firmware_path, lockstep_library
from hil.flash.drives import identify
from hil.flash.errors import FlashError
from hil.flash.params import apply_params
from hil.flash.uds import BusOptions
from hil.outcome import RunOutcome, RunRecord, plant_warnings, run_metadata
from hil.recorder import RecorderProcess, RecorderResult
from hil.rig import BusConfig, NoDriveError, WrongBoardError
from hil.scenario import Scenario
from hil.signals import run_signals
from hil.specs import EvalContext, Measurement, evaluate_all
from plant_emulator.errors import PlantError, RigError
from plant_emulator.lockstep import (
    STATE_NAMES,
    Bus,
    BusGoneError,
    BusStateError,
    Frame,
    LockstepResult,
    TickRecord,
    drain,
    run_lockstep,
)
from plant_emulator.physics import Plant
from plant_emulator.timeline import Timeline
from protocols import drive_states

if TYPE_CHECKING:
    from hil.live import LiveServer
    from hil.rig import BusConfig

IDLE = drive_states()["IDLE"]
# Exit codes of a bus that fails mid-run (docs/hardware.md; hil.rig has 30-32)
EXIT_BUS_STATE = 33  # bus-off or error passive
EXIT_BUS_GONE = 34  # the adapter or interface went away


@contextlib.contextmanager
def _stop_on_signals(flag: list[str]) -> Iterator[None]:
    """SIGINT and SIGTERM end a run between two ticks, never inside a trace write, so
    that everything is stopped and the trace is finished."""
    def handler(signum: int, frame: object) -> None:
        flag.append(signal.Signals(signum).name)
    sigs = (signal.SIGINT, signal.SIGTERM)
    try:
        old = {s: signal.signal(s, handler) for s in sigs}
    except ValueError:  # not the main thread: leave signals to the caller
        yield
        return
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _proc_state(pid: int) -> str:
    """What the kernel says of a process that is alive but silent (stopped, sleeping)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "state unknown"
    return {"T": "stopped", "t": "stopped (traced)", "S": "sleeping", "R": "running",
            "D": "in uninterruptible wait", "Z": "zombie"}.get(state, f"state {state}")


def _write_params(path: Path, firmware: dict[str, float]) -> None:
    lines = ["# firmware parameters of this run, set over UDS "
             "(names and ranges: protocols/params.toml)"]
    lines += [f"{k} = {v!r}" for k, v in firmware.items()]
    path.write_text("\n".join(lines) + "\n")


def _set_params(channel: str, scn: Scenario, timeout_s: float,
                interface: str = "socketcan", bitrate: int | None = None) -> list[str]:
    """The scenario's firmware table, written over UDS and read back; the names written."""
    try:
        _, written = apply_params(channel, scn.node_id, scn.firmware, interface=interface,
                                  bitrate=bitrate, request_timeout_s=timeout_s)
    except FlashError as e:
        raise RigError("firmware", f"setting the scenario's parameters over UDS: {e}") from e
    return written


class _Rig:
    """How a run reaches its bus: the plant's node, the recorder's listener, UDS."""

    def __init__(self, channel: str, bus: BusConfig | None, pycan: bool | None) -> None:
        from hil.rig import open_bus
        from plant_emulator.lockstep import use_pycan
        self.cfg = bus
        self.interface, self.bitrate = "socketcan", None
        self.channel = channel
        if bus is not None:
            r = _resolved(bus)
            self.interface = str(r.get("interface"))
            self.channel = str(r.get("channel"))
            self.bitrate = r.get("bitrate")
        self.pycan = use_pycan(self.interface, pycan)
        self.bus_args = (bus.bus_args() if bus is not None
                         else {"interface": "socketcan", "channel": channel})
        self.open = None if bus is None else (lambda **kw: open_bus(bus, **kw))

    def node(self, node_id: int) -> Bus:
        return Bus(self.channel, node_id, open_bus=self.open, pycan=self.pycan)

    def listen_bus(self) -> dict[str, Any] | None:
        """None: can_spool on the SocketCAN channel; else python-can's Bus (pylisten)."""
        return self.bus_args if self.pycan else None

    def uds(self, node_id: int) -> BusOptions:
        """The drive's UDS server on this bus (an external drive's version and board)."""
        return BusOptions(self.cfg, node_id) if self.cfg is not None else \
            BusOptions.socketcan(self.channel, node_id)


def check_spawn_bus(drive: str, interface: str, channel: str) -> None:
    """HilError for a drive to spawn (the Linux firmware) on a bus other than SocketCAN."""
    if drive == "spawn" and interface != "socketcan":
        from hil.errors import HilError
        raise HilError(f"CAN bus {interface}:{channel}: the harness spawns its Linux "
                       "firmware on SocketCAN only; run a drive on this bus with --drive "
                       "external")


def _resolved(cfg: BusConfig) -> dict[str, Any]:
    from hil.rig import BusOpenError, open_bus
    try:
        return cfg.resolved()
    except Exception:  # open_bus says why, in the words of hil.rig
        open_bus(cfg)
        raise BusOpenError(f"cannot open CAN bus {cfg.describe()}") from None


def _discard_queued(bus: Bus) -> None:
    """What the drive sent before the loop (heartbeats) is not the loop's to count."""
    bus.sock.setblocking(False)
    try:
        while True:
            bus.sock.recv(16)
    except BlockingIOError:
        pass
    finally:
        bus.sock.setblocking(True)


def _meet_external_drive(bus: Bus, uds: BusOptions, timeout_s: float,
                         alive: Callable[[], str | None],
                         expect_board_id: int | None = None
                         ) -> tuple[dict[str, float], dict[str, str]]:
    """A drive the harness did not start: disabled and its fault cleared, it must then
    beat STATUS IDLE at the node id and tell its version and board over UDS (the board
    the rig names, if it names one). Its STATUS, and what the run's metadata records."""
    where = f"node id {uds.node_id} on {uds.bus.describe()}"
    bus.send_command(0, 0.0, clear_fault=True)  # out of FAULT, if it was
    try:
        idle = bus.wait_status(IDLE, timeout_s, alive=alive)
    except RigError as e:
        if "no STATUS frame" not in str(e):
            raise
        raise NoDriveError(f"no drive answers at {where}: no STATUS within {timeout_s:g} s "
                           "(powered? on this bus? this node id?)") from None
    try:
        seen = identify(uds, request_timeout_s=timeout_s)
    except FlashError as e:
        raise NoDriveError(f"the drive at {where} beats STATUS but does not answer over "
                           f"UDS: {e}") from e
    board = "none" if seen.board_id is None else f"0x{seen.board_id:08X}"
    if expect_board_id is not None and seen.board_id != expect_board_id:
        raise WrongBoardError(f"the drive at {where} is board {board}, the rig expects "
                              f"0x{expect_board_id:08X} (--board-id / the rig's board_id)")
    # disabled and cleared while IDLE: a new session, whose SENSOR ticks start at 0
    # whatever the last run's reached (drive.c forget_stream)
    bus.send_command(0, 0.0, clear_fault=True)
    return idle, {"drive_version": seen.version, "drive_board_id": board}


class _Phases:
    """Where a run's wall time went (summary.json metrics.timings_s; a suite sums them):
    each mark is the time since the previous one."""

    def __init__(self, t0: float) -> None:
        self._last = t0
        self.spent: dict[str, float] = {}

    def mark(self, name: str) -> None:
        now = time.monotonic()
        self.spent[name] = self.spent.get(name, 0.0) + now - self._last
        self._last = now

    def done(self) -> dict[str, float]:
        self.mark("other_s")
        return {k: round(v, 4) for k, v in self.spent.items()}


class TickLoop(Protocol):
    """How a HIL run's ticks are paced: called as run_lockstep is; its own figures go into
    summary.json's metrics."""

    mode: str

    def __call__(self, bus: Bus, plant: Plant, n: int, timeline: Timeline,
                 record: TickRecord, frames: list[Frame], **kw: Any) -> LockstepResult: ...

    def metrics(self) -> dict[str, Any]: ...


class LockstepLoop:
    """The plant answers each ACTUATION with the next SENSOR: virtual time."""

    mode = "lockstep"

    def __call__(self, bus: Bus, plant: Plant, n: int, timeline: Timeline,
                 record: TickRecord, frames: list[Frame], **kw: Any) -> LockstepResult:
        return run_lockstep(bus, plant, n, timeline, record, frames, **kw)

    def metrics(self) -> dict[str, Any]:
        return {}


def run_scenario(scn: Scenario, out_dir: Path, *, channel: str = "vcan0",
                 ack_timeout_s: float | None = None, quiet: bool = False,
                 loop: TickLoop | None = None, drive: str = "spawn",
                 progress: Callable[[int, int], None] | None = None,
                 metadata: dict[str, str] | None = None,
                 live: LiveServer | None = None,
                 expect_board_id: int | None = None, bus_cfg: BusConfig | None = None,
                 pycan: bool | None = None) -> RunOutcome:
    """Run ``scn`` end to end; never raises for a broken rig (the outcome says ERROR).
    ``loop`` paces the ticks (default LockstepLoop; hil.wallclock_run's by the clock). ``drive``:
    "spawn" starts the Linux firmware; "external" runs a drive already on the bus at the
    scenario's node id (checked, its parameters set over UDS, left disabled; it must report
    board ``expect_board_id`` if that is given). ``metadata``: more of the trace's metadata
    (where it ran: a labgrid place). ``bus_cfg``: the rig's bus in python-can's terms (None:
    SocketCAN on ``channel``); off SocketCAN, or with ``pycan`` (default: FORCEHIL_PYCAN=1),
    the plant's node and the recorder use python-can's Bus."""
    extra_metadata = dict(metadata or {})
    if drive not in ("spawn", "external"):
        raise ValueError(f"drive must be 'spawn' or 'external', got {drive!r}")
    out_dir.mkdir(parents=True, exist_ok=True)
    in_vm = os.environ.get("FORCEHIL_IN_VM") == "1"
    if ack_timeout_s is None:
        ack_timeout_s = 5.0 if in_vm else 1.0
    rig = _Rig(channel, bus_cfg, pycan)
    channel = rig.channel
    check_spawn_bus(drive, rig.interface, channel)
    exe = firmware_path() if drive == "spawn" else None
    lockstep_library()  # an installed copy builds it into its cache, as the firmware
    params_file = out_dir / "firmware_params.txt"
    _write_params(params_file, scn.firmware)
    record = TickRecord()
    frames: list[Frame] = []
    error: RunError | None = None
    fw: FirmwareProcess | None = None
    bus: Bus | None = None
    rec: RecorderProcess | None = None
    rec_result: RecorderResult | None = None
    timeline: Timeline | None = None
    result = None
    last_status: dict[str, float] | None = None
    t_wall0 = time.monotonic()
    clock = _Phases(t_wall0)
    loop = loop or LockstepLoop()
    metadata = run_metadata(scn, mode=loop.mode, firmware=str(exe) if exe else "external",
                            channel=channel, in_vm=in_vm, drive=drive, **extra_metadata)
    stop: list[str] = []
    plant: Plant | None = None
    frames_after = [0, 0]  # sent, received after the loop (its own counters stop there)
    params_written: list[str] | None = None
    try:
        with _stop_on_signals(stop):
            try:
                plant = Plant(scn.plant_params(), scn.period_s)
                bus = rig.node(scn.node_id)
                watchdog_ms = max(2000, int(ack_timeout_s * 2000))
                wait_s = 30.0 if in_vm else 5.0
                if exe is not None:
                    # The drive boots on its defaults; the scenario's parameters go over
                    # UDS, as they would to a real drive (see below).
                    fw = FirmwareProcess(exe, ["--channel", channel, "--node-id",
                                               str(scn.node_id), "--watchdog-timeout-ms",
                                               str(watchdog_ms)], out_dir / "firmware.log")
                proc = fw

                def why_not() -> str | None:
                    if stop:
                        return f"interrupted by {stop[0]}"
                    return None if proc is None else proc.why_dead()

                if proc is not None:
                    idle = bus.wait_status(IDLE, wait_s, alive=why_not)
                else:
                    idle, seen = _meet_external_drive(bus, rig.uds(scn.node_id), wait_s,
                                                      why_not, expect_board_id)
                    metadata.update(seen)
                metadata["firmware_version"] = (
                    f"{int(idle['fw_major'])}.{int(idle['fw_minor'])}.{int(idle['fw_patch'])}")
                clock.mark("start_s")  # the drive up and IDLE
                rec = RecorderProcess(out_dir / "trace.mcap", bus=channel, node_id=scn.node_id,
                                  period_s=scn.period_s, metadata=metadata,
                                  attachments={scn.path.name: scn.source}, listen=channel,
                                  tap=None if live is None else live.tap(scn.name),
                                  listen_bus=rig.listen_bus())
                timeline = scn.timeline()
                rec.log(0.0, "info", f"run {scn.name}: {scn.n_ticks} ticks of "
                        f"{scn.period_s * 1e6:g} us, firmware {metadata['firmware_version']}")
                clock.mark("recorder_start_s")
                params_written = _set_params(channel, scn, 10.0 if in_vm else 2.0,
                                             rig.interface, rig.bitrate)
                clock.mark("params_s")
                rec.log(0.0, "info", f"firmware parameters set over UDS: "
                        f"{len(params_written)} written ({', '.join(params_written) or 'none'}),"
                        f" all {len(scn.firmware)} read back equal")
                r = rec

                def flush(k: int) -> None:
                    r.feed(frames, record)
                    if progress is not None:
                        progress(k, scn.n_ticks)
                    r.events(timeline.fired, scn.period_s)
                    # a dead listener or recorder stops the run within a block of ticks
                    if (broken := r.broken()) is not None:
                        part, why, seen_ns = broken
                        at = bisect.bisect_right(record.wall_ns, seen_ns) - 1
                        raise RigError(part, why, tick=record.tick[at] if at >= 0 else k)

                _discard_queued(bus)
                rec.window(start_ns=time.time_ns())
                result = loop(bus, plant, scn.n_ticks, timeline, record,
                                                frames,
                                      ack_timeout_s=ack_timeout_s, on_block=flush,
                                      alive=None if fw is None else fw.why_dead, stop=stop)
                clock.mark("loop_s")
                if result.error is None:
                    for w in scn.notes + plant_warnings(plant):
                        rec.log(scn.duration_s, "warning", w)
                    bus.send_command(0, 0.0)
                    frames_after[0] += 1
                    if timeline.ended:
                        rec.log(len(record) * scn.period_s, "info",
                                f"an end event ended the run after {len(record)} of "
                                f"{scn.n_ticks} ticks")
                # However the loop ended, what the drive still sends is taken in and counted
                # before the counting window closes, so the trace is checked against
                # counters that cover what it recorded.
                window_end = time.time_ns()
                with contextlib.suppress(OSError):
                    n_after, window_end = drain(bus, frames, len(record))
                    frames_after[1] += n_after
                rec.window(end_ns=window_end)
                if result.error is not None:
                    raise result.error
            except PlantError as e:
                raise RunError("plant", str(e)) from e
            except RigError as e:
                if stop:
                    raise RunError("hil", f"interrupted by {stop[0]}",
                                         None if e.tick is None else e.tick * scn.period_s
                                         ) from e
                if isinstance(e, (BusStateError, BusGoneError)):  # the bus, not the drive
                    raise RunError("bus", str(e), None if e.tick is None
                                   else e.tick * scn.period_s,
                                   exit_code=EXIT_BUS_STATE if isinstance(e, BusStateError)
                                   else EXIT_BUS_GONE) from e
                why = fw.why_dead() if fw is not None else None
                part = "firmware" if why else e.part
                t = None if e.tick is None else e.tick * scn.period_s
                if why is None and e.part == "firmware" and fw is not None:
                    why = f"firmware not answering (pid {fw.proc.pid} " \
                          f"{_proc_state(fw.proc.pid)}): {e}"
                raise RunError(part, why or str(e), t) from e
    except RunError as e:
        error = e
    finally:
        interrupted = bool(stop)
        if fw is not None:
            fw.stop()
        if bus is not None:
            bus.close()
    measurements: list[Measurement] = []
    if rec is not None:
        try:
            rec.feed(frames, record)
            if result is not None:
                rec.loop_counters({"ticks": len(record),
                                   "frames_tx": result.frames_tx + frames_after[0],
                                   "frames_rx": result.frames_rx + frames_after[1],
                                   "stale_actuations": result.stale_actuations})
            rec.end_of_bus()
            if timeline is not None:
                rec.events(timeline.fired, scn.period_s)
            if error is None:
                partial = rec.snapshot()
                clock.mark("recorder_catch_up_s")  # the writer has all ticks written
                ctx = EvalContext(prediction=predictions.prepare(scn, out_dir),
                                  counters=partial.counters, status=partial.status,
                                  stale_actuations=0 if result is None
                                  else result.stale_actuations)
                measurements = evaluate_all(scn, run_signals(scn.period_s, record,
                                                             partial.telemetry), ctx)
                rec.verdicts(scn.duration_s, [m.to_dict() for m in measurements])
                clock.mark("specs_s")
            else:
                rec.log(len(record) * scn.period_s, "error", str(error))
        except RigError as e:
            error = error or RunError("recorder", str(e))
            measurements = []
            with contextlib.suppress(RigError):
                rec.log(len(record) * scn.period_s, "error", str(error))
        try:
            rec_result = rec.finish()  # written anew from the journal if the recorder died
            clock.mark("trace_finish_s")
        except RigError as e:
            error = error or RunError("recorder", str(e))
            measurements = []
        if rec_result is not None and rec_result.status:
            last_status = rec_result.status[-1][1]
    metrics: dict[str, Any] = {
        "ticks": len(record),
        "ticks_planned": scn.n_ticks,
        "wall_s": time.monotonic() - t_wall0,
        "loop_wall_s": None if result is None else result.wall_s,
        "ticks_per_s": (None if result is None or result.wall_s <= 0
                        else len(record) / result.wall_s),
        # the loop's own counters (the recorder's listener counts the bus: "bus" below)
        "frames_tx": None if result is None else result.frames_tx + frames_after[0],
        "frames_rx": None if result is None else result.frames_rx + frames_after[1],
        "stale_actuations": None if result is None else result.stale_actuations,
        "drive_counters": None if rec_result is None else rec_result.counters,
        "drive_last_state": None if last_status is None else
        STATE_NAMES.get(int(last_status["state"]), "?"),
        "bus_faults": None if result is None or result.faults is None
        else result.faults.to_dict(),
        "bus_io": "python-can" if rig.pycan else "socket",
        **loop.metrics(),
        "timings_s": clock.done(),
    }
    return RunRecord(
        scn, out_dir, loop.mode, metadata, error, measurements, metrics, plant,
        out_dir / "trace.mcap" if rec is not None else None, interrupted,
        parameters={"firmware_written_over_uds": params_written},
        extra={"trace_rebuilt": None if rec is None else rec.rebuilt,
               "trace_counts": None if rec_result is None else rec_result.counts,
               "bus": None if rec_result is None else rec_result.bus}).write()
