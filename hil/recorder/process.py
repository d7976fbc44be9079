"""RecorderProcess: the recorder in a process of its own, and rebuild(), which writes a
trace anew from the run's journal and the listener's spool.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
import weakref
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.journal import JournalWriter, journal_path, read_journal, spool_path
from hil.recorder.listener import BusListener, BusTimeline
from hil.recorder.spool import SpoolReader
from hil.recorder.writer import WRITER_NICE, RecorderResult, RunRecorder, rows_of
from plant_emulator.errors import RigError
from plant_emulator.lockstep import (
    Frame,
    TickRecord,
)

if TYPE_CHECKING:
    from hil.live import LiveTap

# writer ignores SIGTERM and may be blocked sending a reply nobody reads, and
# multiprocessing's exit handler would join it forever. A run always finishes its recorder;
# this only ends the strays, before that handler runs (atexit runs handlers last-in first).
_UNFINISHED: weakref.WeakSet[RecorderProcess] = weakref.WeakSet()


def _kill_unfinished() -> None:
    for r in list(_UNFINISHED):
        if r._proc.is_alive():
            r._proc.kill()
            r._proc.join(5)



class RecorderProcess:
    """The recorder in a process of its own, fed blocks of ticks through a pipe.

    In lockstep the plant and the drive take turns on one core; the recorder (JSON and
    MCAP, the slowest part) works on the other. It ignores SIGINT and SIGTERM and
    finishes the file when the harness says so or when the pipe closes because the
    harness died, so a trace is finished whatever happens to the run.

    On a bus (``listen``) the harness starts the listener itself and keeps a journal of
    everything it sends (hil/journal.py) beside the trace: a recorder that dies, at any
    time, costs nothing, since finish() then writes the trace anew from the journal and
    the listener's spool (rebuild()).
    """

    def __init__(self, path: Path, *, listen: str | None = None, tap: LiveTap | None = None,
                 listen_bus: dict[str, Any] | None = None, **kwargs: Any) -> None:
        """``listen``: a SocketCAN channel to record every frame of from its own socket
        (the frames passed to feed() are then not used); returns once it listens. ``tap``:
        --live's, in the recorder process, where the messages are (not in the journal).
        ``listen_bus``: can.Bus's keyword arguments: listen through python-can's Bus
        (hil.recorder.pylisten) rather than can_spool's socket on ``listen``."""
        self.path = path
        # the trace's time origin, taken once here: a trace rebuilt from the journal keeps it
        kwargs.setdefault("origin_ns", time.time_ns())
        self.listener: BusListener | None = None
        self._journal: JournalWriter | None = None
        self._journal_error: OSError | None = None
        self._bus_ended = False
        spool: Path | None = None
        if listen is not None:
            spool = spool_path(path)
            self.listener = BusListener(listen, spool, bus_args=listen_bus)
            try:
                self._journal = JournalWriter(journal_path(path), kwargs)
            except OSError as e:
                self.listener.close()
                raise RigError("recorder", f"cannot write the run's journal: {e}") from e
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self._conn, path, spool, kwargs, tap),
                                 daemon=False,
                                 name="forcehil-recorder")
        self._proc.start()
        if not _UNFINISHED:  # registered after multiprocessing's own handler: runs before it
            atexit.unregister(_kill_unfinished)
            atexit.register(_kill_unfinished)
        _UNFINISHED.add(self)
        child.close()
        if self.listener is not None:
            self.listener.watch()
        # A writer that lags (MCAP in a loaded VM) must never hold up the tick loop: a
        # blocking pipe write of a block stalled the loop past the drive's SENSOR watchdog.
        # So messages go through an unbounded queue to a thread that does the writes.
        self._outbox: queue.SimpleQueue[tuple[Any, ...] | None] = queue.SimpleQueue()
        self._send_error: BaseException | None = None
        self._sender = threading.Thread(target=self._pump, name="forcehil-recorder-feed",
                                        daemon=True)
        self._sender.start()
        self._frames_done = 0
        self._ticks_done = 0
        self._events_done = 0
        self.listening = listen is not None
        self.result: RecorderResult | None = None
        self.rebuilt: str | None = None  # why the trace was written anew, if it was
        if self.listening:
            try:
                self._reply(60.0)
            except RigError:
                self._proc.join(30)
                if self.listener is not None:
                    self.listener.close()
                raise

    def _pump(self) -> None:
        while (msg := self._outbox.get()) is not None:
            if self._journal is not None and msg[0] != "snapshot":
                try:
                    self._journal.write(msg)
                except OSError as e:  # the run goes on; finish() says so
                    self._journal_error = e
                    self._journal = None
            if self._send_error is not None:
                continue  # the pipe is gone: drop the rest, _send says why
            try:
                self._conn.send(msg)
            except (OSError, EOFError, ValueError) as e:
                self._send_error = e

    def _send(self, msg: tuple[Any, ...]) -> None:
        # with a journal a dead recorder loses nothing: finish() rebuilds from it
        if self._send_error is not None and self._journal is None:
            raise RigError("recorder", f"recorder process {self.why_dead() or 'stopped'}"
                           ) from self._send_error
        self._outbox.put(msg)

    def _flush_outbox(self, timeout_s: float, check: bool = True) -> None:
        """Wait until the sender thread has handed everything queued to the pipe."""
        self._outbox.put(None)
        self._sender.join(timeout_s)
        if self._sender.is_alive():
            self._proc.kill()
            raise RigError("recorder", f"recorder did not take its input within {timeout_s:g} s")
        self._sender = threading.Thread(target=self._pump, name="forcehil-recorder-feed",
                                        daemon=True)
        self._sender.start()
        if check and self._send_error is not None:
            raise RigError("recorder", f"recorder process {self.why_dead() or 'stopped'}"
                           ) from self._send_error

    def why_dead(self) -> str | None:
        if self._proc.is_alive():
            return None
        code = self._proc.exitcode
        if code is not None and code < 0:
            with contextlib.suppress(ValueError):
                return f"was killed by {signal.Signals(-code).name}"
        return f"exited with code {code}"

    def broken(self) -> tuple[str, str, int] | None:
        """A part of the recorder that died during the run: (part, why, CLOCK_REALTIME ns
        when it was seen dead), for the harness to stop the run; None while all is well."""
        if self.listener is not None:
            why = self.listener.failure()
            if why is not None:
                return "bus listener", why, self.listener.ended_ns or time.time_ns()
        if self.result is None and (why := self.why_dead()) is not None:
            lost = "the trace is written anew from the run's journal and bus spool" \
                if self._journal else \
                "the trace is lost from here on"
            return "recorder", f"recorder process {why} during the run ({lost})", time.time_ns()
        return None

    def feed(self, frames: list[Frame], record: TickRecord) -> None:
        """Send what arrived since the last call."""
        n = len(record)
        block = rows_of(record, self._ticks_done, n)
        self._send(("block", [] if self.listening else frames[self._frames_done:], block))
        self._frames_done, self._ticks_done = len(frames), n

    def window(self, start_ns: int | None = None, end_ns: int | None = None) -> None:
        """The span (CLOCK_REALTIME) over which the tick loop counted its frames."""
        self._send(("window", start_ns, end_ns))

    def loop_counters(self, counters: dict[str, int]) -> None:
        """The tick loop's own counts (frames, stale ACTUATIONs), kept in the trace."""
        self._send(("loop", counters))

    def _stop_listener(self) -> None:
        if not self._bus_ended:
            self._bus_ended = True
            info = self.listener.stop() if self.listener is not None else None
            self._send(("end_of_bus", info))

    def end_of_bus(self, timeout_s: float = 600.0) -> RecorderResult:
        """The run is over: stop the listener (after the last frame), record what is still
        queued, write it all."""
        self._stop_listener()
        return self._reply(timeout_s)

    def events(self, fired: list[tuple[int, str, str]], period_s: float) -> None:
        """Send the timeline's events that fired since the last call."""
        new = fired[self._events_done:]
        self._events_done = len(fired)
        for tick, kind, label in new:
            self._send(("event", tick * period_s, kind, label))

    def log(self, t_s: float, level: str, message: str, name: str = "hil") -> None:
        self._send(("log", t_s, level, message, name))

    def verdicts(self, t_s: float, rows: list[dict[str, Any]]) -> None:
        self._send(("verdicts", t_s, rows))

    def snapshot(self, timeout_s: float = 600.0) -> RecorderResult:
        """What the recorder has decoded so far (it keeps writing)."""
        self._send(("snapshot",))
        return self._reply(timeout_s)

    def finish(self, timeout_s: float = 600.0) -> RecorderResult:
        """The finished trace; when the recorder died, it is written anew (rebuild())."""
        if self.result is not None:
            return self.result
        end_sent = not self._bus_ended
        self._stop_listener()
        try:
            if end_sent:  # its reply, read here: else it is taken for finish's, and the
                self._reply(timeout_s)  # recorder blocks sending a large one nobody reads
            self._send(("finish",))
            self.result = self._reply(timeout_s)
            self._proc.join(30)
        except RigError as e:
            if self.listener is None:
                raise
            self.result = self._rebuild(str(e))
        self._discard_journal()
        return self.result

    def _rebuild(self, why: str) -> RecorderResult:
        if self._proc.is_alive():  # it failed but lives on: it must not write the file too
            self._proc.kill()
        self._proc.join(30)
        self._flush_outbox(60.0, check=False)  # the journal holds all that was sent
        if self._journal is None:
            raise RigError("recorder", f"{why}; the run's journal could not be written "
                           f"({self._journal_error}): the trace is lost")
        self._journal.close()
        self.rebuilt = (f"the recorder {why}: the trace was written anew from the run's "
                        f"journal and the bus listener's spool")
        return rebuild(self.path, note=self.rebuilt)

    def _discard_journal(self) -> None:
        """The trace holds everything: the journal and the spool are no longer needed."""
        if self._journal is not None:
            self._outbox.put(None)
            self._sender.join(60)
            self._journal.close()
        for p in (journal_path(self.path), spool_path(self.path)):
            if self.listener is not None:
                with contextlib.suppress(OSError):
                    p.unlink()

    def _reply(self, timeout_s: float) -> RecorderResult:
        t0 = time.monotonic()
        self._flush_outbox(timeout_s)
        if not self._conn.poll(max(0.0, timeout_s - (time.monotonic() - t0))):
            self._proc.kill()
            raise RigError("recorder", f"recorder did not finish within {timeout_s:g} s")
        try:
            status, payload = self._conn.recv()
        except EOFError as e:
            raise RigError("recorder", f"recorder process {self.why_dead()}") from e
        if status != "ok":
            raise RigError("recorder", f"recorder failed: {payload}")
        return payload


class _Recording:
    """What the recorder does with the harness's messages: the recorder process and
    rebuild() (a replay of the journal) share it."""

    def __init__(self, rec: RunRecorder, spool: SpoolReader | None, node_id: int,
                 replay: bool = False) -> None:
        self.rec = rec
        self.spool = spool
        self.bt = BusTimeline(rec, node_id) if spool is not None else None
        self.replay = replay  # the spool is complete: read it as far as the truth goes

    @property
    def listening(self) -> bool:
        return self.bt is not None and self.rec.bus is None

    def drain(self) -> None:
        assert self.bt is not None and self.spool is not None
        self.bt.add_frames(self.spool.read())
        self.bt.flush()

    def _read_frames(self) -> None:
        bt, spool = self.bt, self.spool
        assert bt is not None and spool is not None
        if not self.replay:
            bt.add_frames(spool.read())
            return
        last = bt.stamps[-1] if bt.stamps else 0
        while bt.max_ts <= last and len(recs := spool.read(8192)):
            bt.add_frames(recs)

    def handle(self, msg: tuple[Any, ...]) -> RecorderResult | None:
        """One message; returns the result for those that ask for one."""
        kind, rec, bt = msg[0], self.rec, self.bt
        if kind == "block" and bt is not None:
            bt.add_truth(msg[2])
            if self.listening:
                self._read_frames()
            bt.flush()
        elif kind == "block":
            rec.write_block(msg[1], msg[2])
        elif kind == "window" and bt is not None:
            lo, hi = msg[1:]
            bt.window = [lo if lo is not None else bt.window[0],
                         hi if hi is not None else bt.window[1]]
        elif kind == "loop":
            rec.loop = dict(msg[1])
        elif kind == "end_of_bus":
            self.end_of_bus(msg[1])
            return rec.result()
        elif kind == "event":
            rec.event(*msg[1:])
        elif kind == "log":
            rec.log(*msg[1:])
        elif kind == "verdicts":
            rec.verdicts(*msg[1:])
        elif kind == "snapshot":
            return rec.result()
        elif kind == "finish":
            self.end_of_bus(None)
            return rec.finish()
        return None

    def end_of_bus(self, listener: dict[str, Any] | None) -> None:
        """The listener has stopped (``listener``: how, from the harness; None when the
        harness could not say): the rest of its file, the bus figures."""
        rec, bt, spool = self.rec, self.bt, self.spool
        if bt is None or spool is None or rec.bus is not None:
            return
        bt.add_frames(spool.read())
        bt.flush(final=True)
        info = listener or {}
        failure = info.get("failure")
        rec.bus = {**bt.summary(spool.drops, spool.frames),
                   **({"listener": info["name"]} if "name" in info else {}),
                   "listener_end_record": spool.ended,
                   "listener_exit": info.get("exit"),
                   "listener_failure": failure,
                   "listener_last_frame_ns": spool.last_ns or None}
        if spool.drops:
            rec.log_last("error", f"the kernel dropped {spool.drops} frame(s) before "
                    "the bus listener read them: the trace misses them")
        if failure or not spool.ended:
            last = bt.tick_of(spool.last_ns) * rec.period_s
            rec.log_last("error", f"{failure or 'the bus listener left no end record'}"
                    f" (its last frame at t = {last:.4f} s)")

    def harness_gone(self) -> None:
        """The pipe closed without a finish: the harness died. Its listener stops with it
        (PR_SET_PDEATHSIG) and writes an end record: wait a little for that."""
        if self.listening and self.spool is not None:
            deadline = time.monotonic() + 5.0
            while not self.spool.ended and time.monotonic() < deadline:
                self.drain()
                time.sleep(0.05)
        with contextlib.suppress(RigError):
            self.end_of_bus(None)
        self.rec.log_last("error", "harness stopped without finishing the run")
        self.rec.finish()


def _serve(conn: Connection, parent_end: Connection, path: Path, spool: Path | None,
           kwargs: dict[str, Any], tap: LiveTap | None = None) -> None:
    parent_end.close()  # else the pipe never reads EOF when the harness dies
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    rec: RunRecorder | None = None
    core: _Recording | None = None
    try:
        rec = RunRecorder(path, tap=tap, **kwargs)
        core = _Recording(rec, None if spool is None else SpoolReader(spool), kwargs["node_id"])
        if spool is not None:
            conn.send(("ok", None))
        # The writer may lag and catch up: the tick loop, the drive and the listener (already
        # started, so it keeps its priority) come first when the CPUs are contended.
        with contextlib.suppress(OSError):
            os.nice(WRITER_NICE)
        while True:
            # drain the spool while the harness is quiet; it never waits on us
            if core.listening and not conn.poll(0.02):
                core.drain()
                continue
            try:
                msg = conn.recv()
            except EOFError:  # the harness died: finish what we have
                core.harness_gone()
                return
            reply = core.handle(msg)
            if msg[0] in ("end_of_bus", "snapshot", "finish"):
                conn.send(("ok", reply))
            if msg[0] == "finish":
                return
    except Exception as e:  # report, then let the file be finished
        with contextlib.suppress(Exception):
            conn.send(("error", f"{type(e).__name__}: {e}"))
        if rec is not None:
            with contextlib.suppress(Exception):
                rec.finish()
        raise
    finally:
        if core is not None and core.spool is not None:
            core.spool.close()
        if tap is not None:
            tap.close()


def rebuild(trace: Path, out: Path | None = None, note: str | None = None,
            extra_metadata: dict[str, dict[str, str]] | None = None) -> RecorderResult:
    """Write ``trace`` (or ``out``) anew from the run's journal and the bus listener's
    spool beside it: every frame spooled and every truth row the harness sent. ``note``
    goes to the trace's log."""
    jpath, spath = journal_path(trace), spool_path(trace)
    for p in (jpath, spath):
        if not p.exists():
            raise RigError("recorder", f"cannot rebuild {trace}: {p.name} is missing")
    out = out or trace
    tmp = out.with_name(out.name + ".part")
    msgs = read_journal(jpath)
    first = next(msgs, None)
    if first is None or first[0] != "init":
        raise RigError("recorder", f"cannot rebuild {trace}: {jpath.name} has no start record")
    kw = {k: first[1][k] for k in ("bus", "node_id", "period_s", "metadata", "attachments",
                                   "origin_ns") if k in first[1]}
    rec = RunRecorder(tmp, **kw)
    spool = SpoolReader(spath)
    try:
        for name, meta in (extra_metadata or {}).items():
            rec.add_metadata(name, meta)
        core = _Recording(rec, spool, int(kw["node_id"]), replay=True)
        for msg in msgs:
            if msg[0] not in ("snapshot", "finish"):
                core.handle(msg)
        core.end_of_bus(None)
        if note:
            rec.log_last("warning", note)
        res = rec.finish()
    finally:
        spool.close()
    tmp.replace(out)
    return res
