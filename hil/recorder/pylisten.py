"""The recorder's bus listener over python-can's Bus, for interfaces other than SocketCAN
(and SocketCAN when forced): writes can_spool's file (hil.recorder.spool), so that the rest
of the recorder does not know which listener ran.

    python -m hil.recorder.pylisten --bus JSON --out FILE

JSON: can.Bus's keyword arguments (hil.rig.BusConfig.bus_args). Every frame keeps its
EFF/RTR/ERR flags; a change of python-can's BusState (interfaces that report the
controller's state rather than error frames) is spooled as the error frame SocketCAN
would send for it, so that the trace records it as an event. SIGTERM (or the parent's
death) takes in what is still queued, appends the end record and exits 0; a bus that
goes away ends the file the same way and exits 3 with the cause on stderr.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import struct
import sys
import time
from pathlib import Path
from typing import BinaryIO

from hil.recorder.spool import SPOOL_END, SPOOL_HEAD, SPOOL_MAGIC, SPOOL_REC
from plant_emulator.lockstep import RCVBUF_BYTES, message_id
from protocols.errframes import ERR_FLAG

REC = struct.Struct("<QIIBB6x8s")  # SPOOL_REC's layout, packed without numpy per frame
assert REC.size == SPOOL_REC.itemsize
FLUSH_S = 0.02  # records reach the file within this, as can_spool's
EXIT_GONE = 3


def _state_frame(state: object) -> tuple[int, bytes] | None:
    """The SocketCAN error frame (linux/can/error.h) that says what a BusState says."""
    import can
    if state == can.BusState.ERROR:
        return ERR_FLAG | 0x040, bytes(8)  # bus-off
    if state == can.BusState.PASSIVE:
        return ERR_FLAG | 0x004, bytes((0, 0x30, 0, 0, 0, 0, 0, 0))  # RX and TX passive
    if state == can.BusState.ACTIVE:
        return ERR_FLAG | 0x004, bytes((0, 0x40, 0, 0, 0, 0, 0, 0))  # back to active
    return None


def listen(bus_args: dict[str, object], out: Path) -> int:
    import can


    stop: list[int] = []
    signal.signal(signal.SIGTERM, lambda s, f: stop.append(s))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the harness stops it after the loop
    try:
        bus = can.Bus(**bus_args)
    except Exception as e:  # every backend has its own
        print(f"pylisten: cannot open CAN bus {bus_args}: {e}", file=sys.stderr)
        return 2
    sock = getattr(bus, "socket", None)
    if isinstance(sock, socket.socket):  # SocketCAN: python-can's default buffer drops frames
        try:
            sock.setsockopt(socket.SOL_SOCKET, 33, RCVBUF_BYTES)  # SO_RCVBUFFORCE
        except OSError:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
    parent = os.getppid()
    written = 0
    rows: list[tuple[int, int, int, bytes]] = []
    gone = ""

    def put(ts: int, cid: int, data: bytes) -> None:
        rows.append((ts, cid, min(len(data), 8), data[:8]))

    def flush(f: BinaryIO, end: bool = False) -> None:
        nonlocal written
        out = b"".join([REC.pack(ts, cid, 0, n, 0, d.ljust(8, b"\0")) for ts, cid, n, d in rows])
        written += len(rows)
        if end:
            out += REC.pack(time.time_ns(), written & 0xFFFFFFFF, 0, 0, SPOOL_END, bytes(8))
        f.write(out)
        f.flush()
        rows.clear()

    with out.open("wb") as f:
        f.write(SPOOL_HEAD.pack(SPOOL_MAGIC, time.time_ns()))
        f.flush()
        state = bus.state
        last_flush = time.monotonic()
        try:
            while True:
                timeout = 0.0 if stop else FLUSH_S
                try:
                    msg = bus.recv(timeout)
                except can.CanOperationError as e:
                    gone = str(e)
                    break
                if msg is not None:
                    ts = round(msg.timestamp * 1e9) if msg.timestamp else time.time_ns()
                    put(ts, message_id(msg), bytes(msg.data))
                elif stop:
                    break
                with_state = bus.state
                if with_state != state:
                    state = with_state
                    if (sf := _state_frame(state)) is not None:
                        put(time.time_ns(), *sf)
                if rows and time.monotonic() - last_flush >= FLUSH_S:
                    flush(f)
                    last_flush = time.monotonic()
                if os.getppid() != parent:  # the harness died: end the file
                    break
        finally:
            flush(f, end=True)
            bus.shutdown()
    if gone:
        print(f"pylisten: {bus_args.get('channel')} went away: {gone}", file=sys.stderr)
        return EXIT_GONE
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hil.recorder.pylisten")
    p.add_argument("--bus", required=True, help="can.Bus keyword arguments, as JSON")
    p.add_argument("--out", required=True, type=Path)
    a = p.parse_args(argv)
    return listen(json.loads(a.bus), a.out)


if __name__ == "__main__":
    sys.exit(main())
