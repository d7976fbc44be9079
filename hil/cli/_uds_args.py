"""Bus options shared by the commands that talk to a drive over UDS (`hil flash`, `hil
param`, `hil drives`): python-can's own flags (hil.rig), the node id, the timeout."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_uds_bus_args(p: argparse.ArgumentParser, node_id: bool = True) -> None:
    from hil.rig import add_bus_arguments
    add_bus_arguments(p)
    p.add_argument("--rig", type=Path, default=None, metavar="FILE",
                   help="a rig file ([rig] table: its bus and node_id; the options win)")
    if node_id:
        p.add_argument("--node-id", type=int, default=None,
                       help="drive node id 1..15 (default: the rig's, else 1)")
    p.add_argument("--timeout-s", type=float, default=5.0,
                   help="per-request timeout (default 5 s; raise it on a slow machine)")
    p.add_argument("--isotp", choices=("auto", "kernel", "user"), default=None,
                   help="ISO-TP stack: the kernel's CAN_ISOTP (SocketCAN only), can-isotp over "
                        "python-can (user), or auto: the kernel's where it has one (default "
                        "$FORCEHIL_ISOTP, else auto)")


def rig_bus(args: argparse.Namespace):  # -> hil.rig.Rig (imported lazily)
    """The command line over --rig FILE; python-can's configuration fills the rest."""
    from hil.rig import Rig, rig_layers
    return Rig.merge(rig_layers(args))


def bus_options(args: argparse.Namespace):  # -> BusOptions (imported lazily)
    from hil.flash.uds import BusOptions
    rig = rig_bus(args)
    return BusOptions(rig.bus, 1 if rig.node_id is None else rig.node_id,
                      getattr(args, "isotp", None))


def report_flash_error(cmd: str, e: Exception) -> int:
    """One line on stderr; the error's own exit code (README: flashing, a drive on the
    bench), 2 for any other harness error."""
    code = int(getattr(e, "exit_code", 2))
    print(f"hil {cmd}: error: {e}", file=sys.stderr)
    return code
