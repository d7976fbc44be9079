"""`hil run SCENARIO --out DIR`: one HIL run, a verdict table, trace.mcap and summary.json."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.common import (
    add_bus_args,
    add_live_arg,
    check_bus_bitrate,
    live_server,
    run_target,
    run_where_vcan,
    scenario_sets,
)

if TYPE_CHECKING:
    from hil.modes import RunTarget


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("run", help="run one scenario over real SocketCAN (the rig: "
                       "docs/hardware.md)")
    p.add_argument("scenario", type=Path, help="scenario file (TOML)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value, e.g. --set firmware.mass_rfob_kg=0.8")
    p.add_argument("--mode", choices=("lockstep", "sil", "wallclock"), default="lockstep",
                   help="lockstep HIL over CAN (default), sil: the C core in process (no "
                   "CAN), wallclock: HIL paced by the clock")
    add_bus_args(p)
    add_live_arg(p)
    p.set_defaults(func=run)


def refuse_spawn_off_socketcan(target: RunTarget) -> None:
    """The refusal of hil.run.run_scenario, here: not in the VM it would boot to say it."""
    if target.bus is None or target.drive != "spawn":
        return
    try:
        r = target.bus.resolved()
    except Exception:  # refused with its own message where the bus is opened
        return
    from hil.run import check_spawn_bus
    check_spawn_bus(target.drive, str(r.get("interface")), str(r.get("channel")))


def run(args: argparse.Namespace) -> int:
    from hil import predictions
    from hil.modes import run as run_scenario_in
    from hil.report import verdict_table
    from hil.scenario import check_disk, load_scenario

    scn = load_scenario(args.scenario, scenario_sets(args))  # bad input: exit 2, nothing started
    if args.live is not None:
        from hil.live import parse_address
        parse_address(args.live)
    target = run_target(args, scn, getattr(args, "mode", "lockstep"))  # bad rig: nothing started
    if target.mode != "sil":
        check_bus_bitrate([scn], target, realtime=target.mode == "wallclock")
    check_disk([scn], args.out, columns=target.mode == "sil")
    if not args.runs_only:
        predictions.prepare(scn, args.out)  # on the host: python-control is slow in the VM
    if target.mode != "sil":  # SIL runs in process: no CAN, no VM
        refuse_spawn_off_socketcan(target)  # after the checks above, as in the VM
        code = run_where_vcan(args, [args.out], target.channel)
        if code is not None:
            return code
    with live_server(args) as live:
        outcome = run_scenario_in(scn, args.out, dataclasses.replace(target, live=live))
    print(verdict_table([outcome]))
    for w in outcome.summary.get("warnings", []):
        print(f"warning: {w}")
    print(f"\ntrace: {args.out / 'trace.mcap'}\nsummary: {args.out / 'summary.json'}")
    if outcome.error:
        print(f"hil run: error: {outcome.error}", flush=True)
    if outcome.summary.get("interrupted"):
        return 130
    return outcome.exit_code
