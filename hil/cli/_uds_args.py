"""python-can bus options shared by `hil flash` and `hil param`."""

from __future__ import annotations

import argparse
import sys


def add_uds_bus_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--interface", default="socketcan",
                   help="python-can interface: socketcan, pcan, kvaser, slcan, ... "
                        "(default socketcan)")
    p.add_argument("--channel", default="vcan0", help="channel, e.g. vcan0, can0, PCAN_USBBUS1, "
                                                       "/dev/ttyACM0 (default vcan0)")
    p.add_argument("--bitrate", type=int, default=None,
                   help="bit/s for interfaces that set it (not socketcan)")
    p.add_argument("--node-id", type=int, default=1, help="drive node id 1..15 (default 1)")
    p.add_argument("--timeout-s", type=float, default=5.0,
                   help="per-request timeout (default 5 s; raise it on a slow machine)")


def bus_options(args: argparse.Namespace):  # -> BusOptions (imported lazily)
    from hil.flash.uds import BusOptions
    return BusOptions(args.interface, args.channel, args.bitrate, args.node_id)


def report_flash_error(cmd: str, e: Exception) -> int:
    from hil.flash.errors import FlashError
    code = e.exit_code if isinstance(e, FlashError) else 2
    print(f"hil {cmd}: error: {e}", file=sys.stderr)
    return code
