"""Record the data of every CAN frame with one identifier, a hex line each, until SIGTERM:
`python record_requests.py CHANNEL CAN_ID OUT`. A process of its own, so that recording
takes nothing from the flashing client's ISO-TP thread (the GIL); a raw socket, so that it
sees the frames as the drive does."""

import signal
import socket
import struct
import sys

channel, can_id, out = sys.argv[1], int(sys.argv[2], 0), sys.argv[3]
s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER, struct.pack("=II", can_id, 0x7FF))
s.bind((channel,))
stop = False


def _stop(*_: object) -> None:
    global stop
    stop = True


signal.signal(signal.SIGTERM, _stop)
s.settimeout(0.2)
with open(out, "w") as f:
    print("ready", flush=True)
    while not stop:
        try:
            raw = s.recv(16)
        except TimeoutError:
            continue
        dlc = raw[4]
        f.write(raw[8:8 + dlc].hex() + "\n")
