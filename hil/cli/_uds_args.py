"""Bus options shared by the commands that talk to a drive over UDS (`hil flash`, `hil
param`, `hil drives`): python-can's own flags (hil.rig), the node id, the timeout."""

from __future__ import annotations

import argparse
import sys


def add_uds_bus_args(p: argparse.ArgumentParser, node_id: bool = True) -> None:
    from hil.rig import add_bus_arguments
    add_bus_arguments(p)
    if node_id:
        p.add_argument("--node-id", type=int, default=1, help="drive node id 1..15 (default 1)")
    p.add_argument("--timeout-s", type=float, default=5.0,
                   help="per-request timeout (default 5 s; raise it on a slow machine)")


def bus_options(args: argparse.Namespace):  # -> BusOptions (imported lazily)
    from hil.flash.uds import BusOptions
    from hil.rig import BusConfig
    return BusOptions(BusConfig.from_namespace(args), args.node_id)


def report_flash_error(cmd: str, e: Exception) -> int:
    """One line on stderr; the error's own exit code (README: flashing, a drive on the
    bench), 2 for any other harness error."""
    code = int(getattr(e, "exit_code", 2))
    print(f"hil {cmd}: error: {e}", file=sys.stderr)
    return code
