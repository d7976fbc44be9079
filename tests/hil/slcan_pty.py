"""An slcan (Lawicel ASCII) adapter on a pseudo-terminal, bridged onto a SocketCAN bus: what
a CANable or another serial-line adapter is to a host, without the hardware. python-can's
`slcan` interface opens the pty's path as its channel; the bridge speaks the adapter's side
of the protocol (open/close/bitrate commands answered with CR, classic frames as
``tIIILDD..``, extended as ``TIIIIIIIILDD..``, remote as ``r``/``R``) and moves the frames
to and from a raw CAN socket.

``accept`` stands for the adapter's acceptance filter (the Lawicel M/m registers, which
python-can does not set): python-can's slcan reads its port a byte at a time, which under the
test VM's emulation keeps up with a few frames a second, fewer than the drives' heartbeats."""

from __future__ import annotations

import os
import select
import socket
import struct
import threading
import tty
from types import TracebackType

FRAME = struct.Struct("=IB3x8s")
EFF, RTR = socket.CAN_EFF_FLAG, socket.CAN_RTR_FLAG


class SlcanPty:
    def __init__(self, channel: str, accept: tuple[int, int] | None = None) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line discipline: bytes as they are
        self.path = os.ttyname(self.slave)
        self.sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        if accept is not None:
            self.sock.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER,
                                 struct.pack("=II", accept[0], accept[1]))
        self.sock.bind((channel,))
        self.opened = False
        self.frames_to_bus = self.frames_from_bus = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> SlcanPty:
        self._thread.start()
        return self

    def __exit__(self, t: type[BaseException] | None, e: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()
        os.close(self.master)
        os.close(self.slave)

    def _command(self, line: bytes) -> bytes:
        if not line:
            return b"\r"
        c = chr(line[0])
        if c in "tTrR":
            ext = c in "TR"
            n = 8 if ext else 3
            can_id = int(line[1:1 + n], 16)
            dlc = int(line[1 + n:2 + n])
            data = bytes.fromhex(line[2 + n:2 + n + 2 * dlc].decode()) if c in "tT" else b""
            flags = (EFF if ext else 0) | (RTR if c in "rR" else 0)
            if self.opened:
                self.sock.send(FRAME.pack(can_id | flags, dlc, data.ljust(8, b"\0")))
                self.frames_to_bus += 1
            return b"z\r" if self.opened else b"\a"
        if c == "O":
            self.opened = True
        elif c == "C":
            self.opened = False
        elif c == "V":
            return b"V1013\r"
        elif c == "N":
            return b"NFH01\r"
        return b"\r"  # S<n>, s<btr>, L, F, Z ...: taken

    def _to_line(self, raw: bytes) -> bytes:
        can_id, dlc, data = FRAME.unpack(raw)
        if can_id & socket.CAN_ERR_FLAG:
            return b""
        ext, rtr = bool(can_id & EFF), bool(can_id & RTR)
        ident = can_id & (socket.CAN_EFF_MASK if ext else socket.CAN_SFF_MASK)
        head = ("R" if rtr else "T") if ext else ("r" if rtr else "t")
        ident_s = f"{ident:08X}" if ext else f"{ident:03X}"
        body = "" if rtr else data[:dlc].hex().upper()
        return f"{head}{ident_s}{dlc}{body}\r".encode()

    def _write(self, data: bytes) -> None:
        while data:  # a pty takes what fits in its buffer: write the rest after
            try:
                n = os.write(self.master, data)
            except BlockingIOError:
                select.select([], [self.master], [], 0.05)
                continue
            data = data[n:]

    def _run(self) -> None:
        buf = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master, self.sock], [], [], 0.05)
            if self.master in ready:
                try:
                    buf += os.read(self.master, 4096)
                except OSError:
                    return
                while b"\r" in buf:
                    line, buf = buf.split(b"\r", 1)
                    self._write(self._command(line))
            if self.sock in ready:
                raw = self.sock.recv(16)
                if self.opened and (line := self._to_line(raw)):
                    self._write(line)
                    self.frames_from_bus += 1
