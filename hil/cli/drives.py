"""`hil drives`: the drives that answer on a bus (node id, state, version, board)."""

from __future__ import annotations

import argparse
import sys

from hil.cli._uds_args import add_uds_bus_args, report_flash_error, rig_bus


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("drives", help="list the drives on a bus (functional TesterPresent)")
    add_uds_bus_args(p, node_id=False)
    p.add_argument("--listen-s", type=float, default=0.5,
                   help="how long to collect answers (default 0.5 s)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.errors import HilError
    from hil.flash.drives import list_drives
    from hil.rig import EXIT_NO_DRIVE

    try:
        cfg = rig_bus(args).bus
        drives = list_drives(cfg, args.listen_s, args.timeout_s, args.isotp)
    except HilError as e:
        return report_flash_error("drives", e)
    if not drives:
        print(f"hil drives: no drive answered on {cfg.describe()} within {args.listen_s:g} s",
              file=sys.stderr)
        return EXIT_NO_DRIVE
    print(f"{'node':>4}  {'state':<8} {'version':<9} {'board':<10} slot")
    for d in drives:
        board = "-" if d.board_id is None else f"0x{d.board_id:08X}"
        slot = "-" if d.running_slot is None else "-AB"[d.running_slot] \
            if d.running_slot < 3 else str(d.running_slot)
        print(f"{d.node_id:>4}  {d.state:<8} {d.version:<9} {board:<10} {slot}")
    return 0
