"""Record the data of every CAN frame with one identifier, a hex line each, until SIGTERM:
`python record_requests.py CHANNEL CAN_ID OUT`. A process of its own, so that recording
takes nothing from the flashing client's ISO-TP thread (the GIL); a raw socket, so that it
sees the frames as the drive does. The client sends a whole ISO-TP block at once (BS 0,
STmin 0, frame_txtime 0), faster than this loop reads under TCG: the receive buffer holds
the burst, read to its end after SIGTERM, and the kernel's drop count (SO_RXQ_OVFL) goes
to stdout at the end, so that a lost frame fails the test by name instead of as a short
recording."""

import signal
import socket
import struct
import sys

SO_RCVBUFFORCE, SO_RXQ_OVFL = 33, 40
RCVBUF_BYTES = 8 << 20

channel, can_id, out = sys.argv[1], int(sys.argv[2], 0), sys.argv[3]
s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER, struct.pack("=II", can_id, 0x7FF))
try:
    s.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, RCVBUF_BYTES)
except PermissionError:
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
s.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
s.bind((channel,))
stop = False
dropped = 0


def _stop(*_: object) -> None:
    global stop
    stop = True


signal.signal(signal.SIGTERM, _stop)
s.settimeout(0.2)
with open(out, "w") as f:
    print("ready", flush=True)
    while True:
        if stop:   # what is still queued was sent before the stop: read it to the end
            s.setblocking(False)
        try:
            raw, anc, _flags, _addr = s.recvmsg(16, socket.CMSG_SPACE(4))
        except TimeoutError:
            continue
        except BlockingIOError:
            break
        for level, kind, data in anc:
            if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(data) >= 4:
                dropped = struct.unpack("=I", data[:4])[0]
        dlc = raw[4]
        f.write(raw[8:8 + dlc].hex() + "\n")
print(f"dropped {dropped}", flush=True)
