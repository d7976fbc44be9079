"""The bus listener (can_spool) the harness starts, and BusTimeline, which places its frames
in the run's virtual time and writes them with the plant truth.
"""

from __future__ import annotations

import bisect
import contextlib
import dataclasses
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from hil.recorder.spool import SPOOL_HEAD, spool_tool
from hil.recorder.writer import RunRecorder, rows_of
from plant_emulator.errors import RigError
from plant_emulator.lockstep import (
    DRIVE_MESSAGES,
    LOOP_RX_MESSAGES,
    RX,
    TX,
    Frame,
    TickRecord,
)
from protocols import frame_id


class BusListener:
    """can_spool on the run's bus, started by the harness in a session of its own.

    A terminal's Ctrl-C goes to its whole process group; the listener is not in it, so it
    records the loop's last frames and the harness stops it after them (stop()). A thread
    waits on it, so that a listener that dies during the run is noticed at once (failure()).
    """

    def __init__(self, channel: str, spool: Path, ready_timeout_s: float = 30.0, *,
                 bus_args: dict[str, Any] | None = None) -> None:
        """``bus_args``: can.Bus's keyword arguments: the listener is then
        hil.recorder.pylisten over python-can's Bus (any interface), not can_spool."""
        if bus_args is None:
            exe = spool_tool()
            if not exe.exists():
                raise RigError("recorder", f"bus listener not built: {exe} is missing "
                               "(run `make firmware`)")
            argv = [str(exe), "listen", "--channel", channel, "--out", str(spool)]
            self.name = "can_spool"
        else:
            argv = [sys.executable, "-m", "hil.recorder.pylisten",
                    "--bus", json.dumps(bus_args, default=str), "--out", str(spool)]
            self.name = "pylisten"
            # a Python process: its imports (python-can, numpy) took 20-30 s in a loaded VM
            ready_timeout_s = max(ready_timeout_s, 120.0)
        self.channel = channel
        self.spool = spool
        self._proc = subprocess.Popen(argv,
                                      stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE, start_new_session=True)
        self.pid = self._proc.pid
        self.exit_code: int | None = None  # set by the watcher once it has ended
        self.ended_ns: int | None = None  # CLOCK_REALTIME when it was seen to end
        self.err = ""
        self._asked = False  # stop() was called: an end is no failure
        self._watcher: threading.Thread | None = None
        deadline = time.monotonic() + ready_timeout_s
        while True:  # the header is written once the socket is bound
            with contextlib.suppress(FileNotFoundError):
                if spool.stat().st_size >= SPOOL_HEAD.size:
                    break
            if self._proc.poll() is not None or time.monotonic() > deadline:
                self._proc.kill()
                err = (self._proc.communicate()[1] or b"").decode(errors="replace").strip()
                raise RigError("recorder", f"bus listener on {channel} did not start: "
                               f"{err or f'exit code {self._proc.returncode}'}")
            time.sleep(0.005)

    def watch(self) -> None:
        """Start waiting on it (after any fork: a forked thread would be a dead copy)."""
        self._watcher = threading.Thread(target=self._wait, name="forcehil-listener-watch",
                                         daemon=True)
        self._watcher.start()

    def _wait(self) -> None:
        assert self._proc.stderr is not None
        err = self._proc.stderr.read()  # until it exits
        self._proc.wait()
        self.err = err.decode(errors="replace").strip()
        self.ended_ns = time.time_ns()
        self.exit_code = self._proc.returncode

    def how_ended(self) -> str:
        code = self.exit_code
        if code is None:
            return "running"
        if code < 0:
            with contextlib.suppress(ValueError):
                return f"killed by {signal.Signals(-code).name}"
            return f"killed by signal {-code}"
        return f"exit code {code}" + (f": {self.err}" if self.err else "")

    def failure(self) -> str | None:
        """Why it ended before the harness stopped it; None while it listens."""
        if self._asked or self.exit_code is None:
            return None
        return (f"{self.name} (pid {self.pid}) on {self.channel} ended during the run "
                f"({self.how_ended()}): the trace has no frames after it")

    def stop(self, timeout_s: float = 60.0) -> dict[str, Any]:
        """Stop it (it spools what its socket still holds, then an end record); how it
        ended, for the recorder."""
        failed = self.failure()
        self._asked = True
        if self._proc.poll() is None:
            self._proc.send_signal(signal.SIGTERM)
        if self._watcher is None:
            self.watch()
        assert self._watcher is not None
        self._watcher.join(timeout_s)
        if self._watcher.is_alive():
            self._proc.kill()
            self._watcher.join()
        return {"pid": self.pid, "name": self.name, "exit": self.how_ended(), "failure": failed,
                "ended_ns": self.ended_ns}

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()


class BusTimeline:
    """Frames from the listener placed in virtual time, written with the plant truth in
    tick order.

    A frame belongs to the last tick whose start (TickRecord.wall_ns, CLOCK_REALTIME)
    precedes the kernel's receive time, so frames the faults drop, corrupt or reorder
    still get sane times. Tick j is written once a frame received after tick j+1 started
    has been read: the socket queue is in time order, so tick j has all its frames.
    """

    def __init__(self, rec: RunRecorder, node_id: int) -> None:
        self.rec = rec
        self.plant_ids = {frame_id(m, node_id) for m in ("SENSOR", "COMMAND")}
        self.drive_ids = {frame_id(m, node_id) for m in DRIVE_MESSAGES}
        # the loop counts only what its socket takes in: the window counts the same
        self.loop_rx_ids = {frame_id(m, node_id) for m in LOOP_RX_MESSAGES}
        self.truth = TickRecord()
        self.stamps: list[int] = []
        self.ticks: list[int] = []
        self.rows_done = 0
        self.frames: list[tuple[int, int, bytes]] = []  # (kernel ns, id, data) not written
        self.max_ts = 0
        self.last_idx = 0
        # frames per direction within the loop's window (the loop's own counters' span)
        self.window: list[int | None] = [None, None]
        self.counts = {"plant": 0, "drive": 0, "other": 0}
        self.in_window = {"plant": 0, "drive": 0, "other": 0}

    def add_truth(self, r: TickRecord) -> None:
        for f in dataclasses.fields(TickRecord):
            getattr(self.truth, f.name).extend(getattr(r, f.name))
        self.stamps.extend(r.wall_ns)
        self.ticks.extend(r.tick)
        if len(self.stamps) != len(self.ticks):
            raise RigError("recorder", "the tick loop sent truth rows without wall_ns: "
                           "frames from the bus cannot be placed in time")

    def add_frames(self, recs: np.ndarray) -> None:
        if not len(recs):
            return
        ids = recs["can_id"].tolist()  # with the EFF/RTR/ERR flags: the trace keeps them
        ts = recs["ts"].tolist()
        lens = recs["len"].tolist()
        data = [bytes(d)[:n] for d, n in zip(recs["data"], lens, strict=True)]
        self.frames.extend(zip(ts, ids, data, strict=True))
        self.max_ts = max(self.max_ts, max(ts))

    def _side(self, cid: int) -> str:
        return "plant" if cid in self.plant_ids else "drive" if cid in self.drive_ids \
            else "other"

    def flush(self, final: bool = False) -> None:
        stamps = self.stamps
        if final:
            upto_row, upto_ts = len(stamps), None
        else:
            w = bisect.bisect_right(stamps, self.max_ts) - 1
            if w <= self.rows_done:
                return
            upto_row, upto_ts = w, stamps[w]
        n = len(self.frames)
        if upto_ts is not None:
            n = 0
            while n < len(self.frames) and self.frames[n][0] < upto_ts:
                n += 1
        out: list[Frame] = []
        lo, hi = self.window
        inside = self.in_window
        counts = self.counts
        idx = self.last_idx
        for ts, cid, data in self.frames[:n]:
            idx = max(idx, bisect.bisect_right(stamps, ts, lo=idx) - 1)
            tick = self.ticks[idx] if stamps else 0
            side = self._side(cid)
            counts[side] += 1
            if lo is not None and ts > lo and (hi is None or ts <= hi) and (
                    side != "drive" or cid in self.loop_rx_ids):
                inside[side] += 1
            out.append(Frame(tick, ts, cid, data, TX if side == "plant" else RX))
        self.last_idx = idx
        del self.frames[:n]
        base = self.rows_done
        rows = rows_of(self.truth, 0, upto_row - base)
        for f in dataclasses.fields(TickRecord):
            del getattr(self.truth, f.name)[:upto_row - base]
        self.rows_done = upto_row
        self.rec.write_block(out, rows)

    def tick_of(self, ns: int) -> int:
        """The tick that was running at CLOCK_REALTIME ``ns`` (0 before the first)."""
        i = bisect.bisect_right(self.stamps, ns) - 1
        return self.ticks[i] if i >= 0 else 0

    def summary(self, drops: int, frames: int) -> dict[str, Any]:
        lo, hi = self.window
        return {"listener": "can_spool", "frames_recorded": frames, "kernel_drops": drops,
                "frames_plant": self.counts["plant"], "frames_drive": self.counts["drive"],
                "frames_other": self.counts["other"],
                "window_start_ns": lo, "window_end_ns": hi,
                "window_drive_messages": list(LOOP_RX_MESSAGES),
                "window_frames_plant": self.in_window["plant"] if lo is not None else None,
                "window_frames_drive": self.in_window["drive"] if lo is not None else None}


