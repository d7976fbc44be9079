"""Flash benchmark: a 256 KiB image over vcan through both ISO-TP stacks of the client,
beside two of the kernel's own CAN_ISOTP sockets moving the same bytes in the same
blocks (the link's ceiling on this machine), with the frames counted on the bus against
the ISO-TP minimum for what was moved, and the time those frames take on a real bus.
Rates are timed with no other socket on the bus; the frames are counted in a session
of their own. The pair and the kernel-socket client take turns for --rounds rounds, and
the median round's ratio is the figure, since a shared machine's load moves both. Per
TransferData block, the counted session's frames (kernel receive times) give where the
time goes: the drive's flow control, the consecutive frames, the drive's answer, the
client's turn before its next request.

    python -m hil.vcan exec -- .venv/bin/python -m bench.flash_bench [--channel vcan0]

Needs vcan (natively, or the VM: then the time is TCG's, 15-30x slower than native;
the frame counts and the bus figures do not depend on it, and the ratios compare runs
of the same boot). Exit 1 with --check if the kernel-socket client is below half the
pair's rate in the median round (frame_txtime zero, the client's options) or its frames
exceed the minimum by more than 0.2 %.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import isotp  # noqa: E402

import protocols  # noqa: E402
from hil import image as img_mod  # noqa: E402
from hil.flash.client import FlashReport, flash_image  # noqa: E402
from hil.flash.fwbuild import build_version  # noqa: E402
from hil.flash.uds import (  # noqa: E402
    CAN_ISOTP_FRAME_TXTIME_ZERO,
    BusOptions,
    IsotpChoice,
    uds_ids,
)
from hil.rig import BusConfig  # noqa: E402
from protocols.isotp import first_frame_pci, parse_first_frame  # noqa: E402

IMAGE_BYTES = 256 * 1024
# Classic CAN, 11-bit id, 8 data bytes: 108 bits + 3 bits interframe space; bit stuffing
# adds at most 24 bits (one per 4 of the 98 stuffable bits after the first).
BITS_NOMINAL = 111
BITS_WORST = 135
PAIR_NODE = 15          # the kernel pair talks on the UDS ids of a node that is not there
# asm-generic/socket.h values Python's socket module does not export
SO_RCVBUFFORCE = 33     # a receive buffer above the sysctl's cap (root)
SO_RXQ_OVFL = 40        # the count of drops, in each datagram's cmsg
SO_TIMESTAMPNS = 35     # the kernel's receive time, a struct timespec in each cmsg
FRAME = struct.Struct("=IB3x8s")
SID_TRANSFER = 0x36
MAX_EXCESS = 0.002


def isotp_frames(pdu_len: int) -> int:
    """Frames ISO-TP (classic, normal addressing) needs for one PDU, without flow control."""
    if pdu_len <= 7:
        return 1
    return 1 + math.ceil((pdu_len - (8 - len(first_frame_pci(pdu_len)))) / 7)


def minimum_frames(image_bytes: int, block_data: int, fc_per_pdu: int = 1) -> int:
    """TransferData requests of block_data bytes (+2: SID, counter), one FC and one
    single-frame response each: the floor for moving the image with that block size."""
    n_blocks = math.ceil(image_bytes / block_data)
    last = image_bytes - (n_blocks - 1) * block_data
    frames = (n_blocks - 1) * isotp_frames(block_data + 2) + isotp_frames(last + 2)
    return frames + n_blocks * (fc_per_pdu + 1)


def pdu_starts(frames: list[bytes]) -> list[tuple[int, int]]:
    """(length, SID) of every PDU that begins in frames (single and first frames)."""
    out = []
    for d in frames:
        pci = d[0] >> 4
        if pci == 0:
            out.append((d[0] & 0xF, d[1]))
        elif pci == 1:
            n, at = parse_first_frame(d)
            out.append((n, d[at]))
    return out


def session_minimum(frames: list[bytes], image_bytes: int, block_data: int) -> int:
    """The floor for the session the frames carry: the image in TransferData blocks
    (minimum_frames), and every other request and response at its ISO-TP minimum (FF +
    CFs + one FC when segmented). A repeated block or an extra flow control is excess."""
    n = minimum_frames(image_bytes, block_data)
    for length, sid in pdu_starts(frames):
        if sid not in (SID_TRANSFER, SID_TRANSFER | 0x40):
            n += isotp_frames(length) + (length > 7)
    return n


class RawListener:
    """A CAN_RAW socket taking the drive's UDS ids into a large buffer, read after the run
    so that counting costs the transfer nothing; SO_RXQ_OVFL tells if any were dropped,
    and the kernel's receive time of each frame (SO_TIMESTAMPNS) times a block's phases."""

    def __init__(self, channel: str, ids: tuple[int, ...]) -> None:
        self.s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        self.s.setsockopt(socket.SOL_CAN_RAW, socket.CAN_RAW_FILTER,
                          b"".join(struct.pack("=II", i, 0x7FF) for i in ids))
        try:
            self.s.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, 256 << 20)
        except OSError:   # not root: the largest the sysctl allows
            self.s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 256 << 20)
        self.s.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
        self.s.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.s.bind((channel,))

    def drain(self) -> tuple[list[tuple[int, bytes, int]], int]:
        """The frames so far as (id, data padded to its DLC, kernel receive time in ns)
        and the kernel's drop count."""
        self.s.setblocking(False)
        out: list[tuple[int, bytes, int]] = []
        dropped = 0
        while True:
            try:
                raw, anc, _, _ = self.s.recvmsg(FRAME.size, socket.CMSG_SPACE(4)
                                                + socket.CMSG_SPACE(16))
            except BlockingIOError:
                return out, dropped
            can_id, dlc, data = FRAME.unpack(raw)
            t_ns = 0
            for level, kind, val in anc:
                if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL:
                    dropped = struct.unpack("=I", val[:4])[0]
                elif level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
                    sec, ns = struct.unpack("=qq", val[:16])
                    t_ns = sec * 1_000_000_000 + ns
            out.append((can_id, data[:dlc], t_ns))

    def close(self) -> None:
        self.s.close()


PHASES = ("request FF -> drive's FC", "FC -> last CF", "last CF -> drive's answer",
          "answer -> next request FF")


def block_phases(frames: list[tuple[int, bytes, int]], req_id: int,
                 resp_id: int) -> dict[str, list[float]]:
    """Per TransferData block of a session (stamped frames, in bus order), the seconds of
    each of PHASES: the drive's flow control, the client's consecutive frames, the drive's
    answer after the last of them, and the client's turn before its next request."""
    out: dict[str, list[float]] = {p: [] for p in PHASES}
    left = 0           # the block's bytes still to come in consecutive frames
    t: dict[str, int] = {}
    for can_id, d, ns in frames:
        pci = d[0] >> 4
        if can_id == req_id and pci == 1:
            n, at = parse_first_frame(d)
            if d[at] != SID_TRANSFER:
                t.clear()
                continue
            if "answer" in t:
                out[PHASES[3]].append((ns - t["answer"]) / 1e9)
            t = {"ff": ns}
            left = n - (len(d) - at)
        elif can_id == resp_id and pci == 3 and "ff" in t and "fc" not in t:
            t["fc"] = ns
            out[PHASES[0]].append((ns - t["ff"]) / 1e9)
        elif can_id == req_id and pci == 2 and "fc" in t and left > 0:
            left -= len(d) - 1
            if left <= 0:
                t["cf"] = ns
                out[PHASES[1]].append((ns - t["fc"]) / 1e9)
        elif (can_id == resp_id and pci == 0 and "cf" in t and "answer" not in t
              and d[1] == SID_TRANSFER | 0x40):
            t["answer"] = ns
            out[PHASES[2]].append((ns - t["cf"]) / 1e9)
    return out


def kernel_pair(channel: str, block_data: int, total: int, txtime_zero: bool) -> float:
    """Seconds two CAN_ISOTP sockets take to move total bytes as TransferData-sized PDUs,
    each answered by a 2-byte single frame (the drive's positive response)."""
    a, b = uds_ids(PAIR_NODE)
    tx, rx = isotp.socket(timeout=30), isotp.socket(timeout=30)
    if txtime_zero:
        for s in (tx, rx):
            s.set_opts(frame_txtime=CAN_ISOTP_FRAME_TXTIME_ZERO)
    tx.bind(channel, isotp.Address(isotp.AddressingMode.Normal_11bits, txid=a, rxid=b))
    rx.bind(channel, isotp.Address(isotp.AddressingMode.Normal_11bits, txid=b, rxid=a))
    n = math.ceil(total / block_data)
    pdu = bytes([SID_TRANSFER, 1]) + os.urandom(block_data)
    errors: list[BaseException] = []

    def answer() -> None:
        try:
            for _ in range(n):
                if rx.recv() is None:
                    raise TimeoutError("kernel pair: no PDU within 30 s")
                rx.send(bytes([SID_TRANSFER | 0x40, 1]))
        except BaseException as e:
            errors.append(e)

    th = threading.Thread(target=answer, daemon=True)
    th.start()
    try:
        t0 = time.monotonic()
        for _ in range(n):
            tx.send(pdu)
            if tx.recv() is None:
                raise TimeoutError(f"kernel pair: no answer within 30 s {errors}")
        dt = time.monotonic() - t0
    finally:
        th.join(35)
        tx.close()
        rx.close()
    if errors:
        raise errors[0]
    return dt


@dataclass
class ClientRun:
    rep: FlashReport          # the timed run: nothing else on the bus, as for the pair
    frames: int               # the counted run's frames on the bus, and its minimum
    minimum: int
    dropped: int
    phases: dict[str, list[float]]  # the counted run's (block_phases)


def flash_fresh(channel: str, node_id: int, image: img_mod.Image,
                stack: IsotpChoice) -> FlashReport:
    """Flash image into a fresh drive (v1.0.0, its own flash file) with the given stack."""
    with tempfile.TemporaryDirectory() as tmp:
        fw = subprocess.Popen([str(build_version("1.0.0")), "--channel", channel,
                               "--node-id", str(node_id), "--flash", f"{tmp}/flash.bin"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(1.0)
            rep = flash_image(BusOptions(BusConfig("socketcan", channel), node_id, stack),
                              image, request_timeout_s=10.0, reset=False)
            time.sleep(0.3)
        finally:
            fw.terminate()
            fw.wait(10)
    return rep


def client_run(channel: str, node_id: int, image: img_mod.Image, stack: IsotpChoice,
               timed: FlashReport | None = None) -> ClientRun:
    """A session timed with no other socket on the bus (a listener's socket costs every
    frame a delivery, which the pair's runs do not pay either), unless one is given, and
    one counted."""
    rep = timed or flash_fresh(channel, node_id, image, stack)
    listener = RawListener(channel, uds_ids(node_id))
    try:
        counted = flash_fresh(channel, node_id, image, stack)
        stamped, dropped = listener.drain()
    finally:
        listener.close()
    frames = [d for _, d, _ in stamped]
    return ClientRun(rep, len(frames), session_minimum(frames, counted.image_bytes,
                                                       counted.block_len), dropped,
                     block_phases(stamped, *uds_ids(node_id)))


def rate(nbytes: int, seconds: float) -> str:
    return f"{nbytes / seconds / 1024:7.1f} KiB/s ({seconds:6.2f} s)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--channel", default="vcan0")
    ap.add_argument("--node-id", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=3,
                    help="rounds of the pair and the kernel-socket client, taking turns")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if the kernel-socket client is below half the pair's rate "
                         "or its frames exceed the ISO-TP minimum by more than 0.2 %%")
    args = ap.parse_args(argv)
    if args.rounds < 1:
        ap.error(f"--rounds: must be at least 1, got {args.rounds}")
    if not hasattr(socket, "CAN_ISOTP"):
        print("flash_bench: error: this Python has no socket.CAN_ISOTP", file=sys.stderr)
        return 2
    key = img_mod.load_signing_key(ROOT / "tests" / "data" / "keys" / "TEST_ONLY_ed25519.key")
    image = img_mod.build(os.urandom(IMAGE_BYTES - img_mod.header_size()), "9.9.9", key)
    nbytes = len(image.to_bytes())
    block_data = int(protocols.load_uds()["transfer"]["max_block_len"]) - 2
    print(f"image                           {nbytes} bytes ({nbytes // 1024} KiB), "
          f"TransferData blocks of {block_data} bytes", flush=True)
    try:
        pair_default = kernel_pair(args.channel, block_data, nbytes, txtime_zero=False)
        print(f"kernel pair, default options    {rate(nbytes, pair_default)}", flush=True)
        # the pair and the kernel-socket client take turns: the load of a shared machine
        # moves both rates from one second to the next; the median round is the figure
        rounds: list[tuple[float, FlashReport]] = []
        for i in range(args.rounds):
            p = kernel_pair(args.channel, block_data, nbytes, txtime_zero=True)
            c = flash_fresh(args.channel, args.node_id, image, "kernel")
            rounds.append((p, c))
            print(f"round {i + 1}: pair (frame_txtime zero) {rate(nbytes, p)}, client "
                  f"{rate(nbytes, c.transfer_s)}: {p / c.transfer_s:.2f} x", flush=True)
    except OSError as e:
        print(f"flash_bench: error: kernel CAN_ISOTP on {args.channel}: {e}", file=sys.stderr)
        return 2
    pair_zero, timed = sorted(rounds, key=lambda r: r[0] / r[1].transfer_s)[len(rounds) // 2]
    print(f"kernel pair, frame_txtime zero  {rate(nbytes, pair_zero)} (the median round)",
          flush=True)
    ok = True
    for stack in ("kernel", "user"):
        r = client_run(args.channel, args.node_id, image, stack,
                       timed if stack == "kernel" else None)
        share = pair_zero / r.rep.transfer_s
        excess = r.frames / r.minimum - 1
        print(f"client, {stack:<6} ({r.rep.transport})")
        print(f"  transfer                      {rate(nbytes, r.rep.transfer_s)}, "
              f"{share:.2f} x the pair (frame_txtime zero), "
              f"{pair_default / r.rep.transfer_s:.2f} x the pair (default)")
        print(f"  session                       total {r.rep.total_s:.2f} s; "
              + ", ".join(f"{k} {v:.2f}" for k, v in r.rep.steps_s.items()))
        print(f"  frames on the bus             {r.frames}, ISO-TP minimum {r.minimum} "
              f"({100 * excess:+.3f} %), dropped by the listener {r.dropped}")
        ph = r.phases
        if ph[PHASES[1]]:
            print(f"  per block, medians of {len(ph[PHASES[1]])} (the counted run: a listener "
                  "on the bus)")
            for p in PHASES:
                if ph[p]:
                    print(f"    {p:<28s}{statistics.median(ph[p]) * 1e3:7.2f} ms "
                          f"(min {min(ph[p]) * 1e3:.2f}, max {max(ph[p]) * 1e3:.2f})")
        for bps in (500_000, 1_000_000):
            t_nom = r.frames * BITS_NOMINAL / bps
            print(f"  on {bps // 1000:4d} kbit/s               {t_nom:.2f} s "
                  f"({r.frames * BITS_WORST / bps:.2f} s with worst-case bit stuffing), "
                  "bus-limited", flush=True)
        if stack == "kernel":
            ok = share >= 0.5 and excess <= MAX_EXCESS and r.dropped == 0
    return 1 if args.check and not ok else 0


if __name__ == "__main__":
    raise SystemExit(main())
