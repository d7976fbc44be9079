"""Round trips between two processes over raw PF_CAN sockets on vcan0; prints frames/s.

The child echoes every frame with id 0x100 back as id 0x101; the parent sends the next
frame only after the echo of the previous one came back (lockstep, like the HIL tick).
"""

from __future__ import annotations

import os
import socket
import struct
import sys
import time

FMT = "=IB3x8s"
PING, PONG = 0x100, 0x101


def sock(iface: str, can_id: int) -> socket.socket:
    s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER, struct.pack("=II", can_id, 0x7FF))
    s.bind((iface,))
    s.settimeout(10.0)
    return s


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    iface = sys.argv[2] if len(sys.argv) > 2 else "vcan0"
    pong = sock(iface, PING)
    ping = sock(iface, PONG)
    pid = os.fork()
    if pid == 0:
        ping.close()
        try:
            for _ in range(n):
                _, _, data = struct.unpack(FMT, pong.recv(16))
                pong.send(struct.pack(FMT, PONG, 8, data))
        finally:
            os._exit(0)
    pong.close()
    t0 = time.perf_counter()
    for i in range(n):
        ping.send(struct.pack(FMT, PING, 8, struct.pack("<Q", i)))
        _, _, data = struct.unpack(FMT, ping.recv(16))
        if struct.unpack("<Q", data)[0] != i:
            print(f"round trip {i}: wrong echo", file=sys.stderr)
            return 1
    dt = time.perf_counter() - t0
    os.waitpid(pid, 0)
    print(
        f"pingpong: {n} round trips on {iface}: {n / dt:.0f} round trips/s, "
        f"{2 * n / dt:.0f} frames/s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
