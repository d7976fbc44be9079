"""Send N frames from one raw PF_CAN socket on vcan0, receive them on another, check them.

Run where vcan0 exists (``python -m hil.vcan exec -- python can_burst.py [N]``). Prints the
rate and exits non-zero on any lost, changed or reordered frame.
"""

from __future__ import annotations

import socket
import struct
import sys
import time

FMT = "=IB3x8s"


def frame(i: int) -> bytes:
    can_id = 0x100 + (i % 0x600)
    data = struct.pack("<II", i, i ^ 0xA5A5A5A5)
    return struct.pack(FMT, can_id, 8, data)


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    iface = sys.argv[2] if len(sys.argv) > 2 else "vcan0"
    tx = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    rx = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    tx.bind((iface,))
    rx.bind((iface,))
    rx.settimeout(5.0)
    burst = 100
    t0 = time.perf_counter()
    for start in range(0, n, burst):
        stop = min(n, start + burst)
        for i in range(start, stop):
            tx.send(frame(i))
        for i in range(start, stop):
            got = rx.recv(16)
            if got != frame(i):
                can_id, _dlc, data = struct.unpack(FMT, got)
                print(f"frame {i}: got id {can_id:#x} data {data.hex()}", file=sys.stderr)
                return 1
    dt = time.perf_counter() - t0
    print(f"burst: {n} frames on {iface} in order, {n / dt:.0f} frames/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
