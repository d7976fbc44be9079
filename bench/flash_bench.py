"""Flash benchmark: a 256 KiB image over vcan, frames counted on the bus, compared with
the minimum ISO-TP needs and with what a 500 kbit/s and a 1 Mbit/s classic bus allow.

    python -m hil.vcan exec -- .venv/bin/python bench/flash_bench.py [--channel vcan0]

Needs vcan (natively, or the VM: then the time is TCG's, 15-30x slower than native;
the frame counts and the bus figures do not depend on it).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import can  # noqa: E402

import protocols  # noqa: E402
from hil import image as img_mod  # noqa: E402
from hil.flash.client import flash_image  # noqa: E402
from hil.flash.fwbuild import build_version  # noqa: E402
from hil.flash.uds import BusOptions  # noqa: E402

IMAGE_BYTES = 256 * 1024
# Classic CAN, 11-bit id, 8 data bytes: 108 bits + 3 bits interframe space; bit stuffing
# adds at most 24 bits (one per 4 of the 98 stuffable bits after the first).
BITS_NOMINAL = 111
BITS_WORST = 135


def isotp_frames(pdu_len: int) -> int:
    """Frames ISO-TP (classic, normal addressing) needs for one PDU, without flow control."""
    if pdu_len <= 7:
        return 1
    return 1 + math.ceil((pdu_len - 6) / 7)


def minimum_frames(image_bytes: int, block_data: int, fc_per_pdu: int = 1) -> int:
    """TransferData requests of block_data bytes (+2: SID, counter), one FC and one
    single-frame response each: the floor for moving the image with that block size."""
    n_blocks = math.ceil(image_bytes / block_data)
    last = image_bytes - (n_blocks - 1) * block_data
    frames = (n_blocks - 1) * isotp_frames(block_data + 2) + isotp_frames(last + 2)
    return frames + n_blocks * (fc_per_pdu + 1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channel", default="vcan0")
    ap.add_argument("--node-id", type=int, default=1)
    args = ap.parse_args(argv)
    key = img_mod.load_signing_key(ROOT / "tests" / "data" / "keys" / "TEST_ONLY_ed25519.key")
    payload = os.urandom(IMAGE_BYTES - img_mod.header_size())
    image = img_mod.build(payload, "9.9.9", key)
    req, resp = (protocols.frame_id("UDS_REQUEST", args.node_id),
                 protocols.frame_id("UDS_RESPONSE", args.node_id))
    counts = {req: 0, resp: 0}
    stop = threading.Event()

    def monitor() -> None:
        with can.Bus(interface="socketcan", channel=args.channel,
                     can_filters=[{"can_id": req, "can_mask": 0x7FF},
                                  {"can_id": resp, "can_mask": 0x7FF}]) as bus:
            with contextlib.suppress(OSError, AttributeError):   # count every frame, even slow
                bus.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUFFORCE, 16 << 20)
            while not stop.is_set():
                m = bus.recv(0.1)
                if m is not None:
                    counts[m.arbitration_id] = counts.get(m.arbitration_id, 0) + 1

    with tempfile.TemporaryDirectory() as tmp:
        fw = subprocess.Popen([str(build_version("1.0.0")), "--channel", args.channel,
                               "--node-id", str(args.node_id), "--flash", f"{tmp}/flash.bin"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        th = threading.Thread(target=monitor, daemon=True)
        th.start()
        try:
            time.sleep(1.0)
            rep = flash_image(BusOptions.socketcan(args.channel, args.node_id), image,
                              request_timeout_s=10.0, reset=False)
        finally:
            time.sleep(0.3)
            stop.set()
            th.join()
            fw.terminate()
            fw.wait(10)
    frames = counts[req] + counts[resp]
    block = rep.block_len
    min_ours = minimum_frames(rep.image_bytes, block)
    min_max = minimum_frames(rep.image_bytes, 4095 - 2)
    raw = math.ceil(rep.image_bytes / 7)
    print(f"image                 {rep.image_bytes} bytes ({rep.image_bytes // 1024} KiB), "
          f"{rep.blocks} TransferData blocks of {block} bytes")
    print(f"time (this machine)   total {rep.total_s:.2f} s, transfer {rep.transfer_s:.2f} s "
          f"({rep.image_bytes / rep.transfer_s / 1024:.1f} KiB/s); "
          + ", ".join(f"{k} {v:.2f}" for k, v in rep.steps_s.items()))
    print(f"frames on the bus     {frames} (tester {counts[req]}, drive {counts[resp]}), "
          "whole session")
    print(f"minimum for ISO-TP    {min_ours} with {block}-byte blocks (FF + CFs, 1 FC, 1 "
          f"response per block); {min_max} with 4093-byte blocks; {raw} = bytes / 7 (no "
          "protocol at all)")
    for rate in (500_000, 1_000_000):
        t_nom = frames * BITS_NOMINAL / rate
        t_worst = frames * BITS_WORST / rate
        print(f"on {rate // 1000:4d} kbit/s         {t_nom:.2f} s ({t_worst:.2f} s with worst-case "
              f"bit stuffing) for the {frames} frames, bus-limited")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
