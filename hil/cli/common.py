"""Pieces shared by subcommands."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any


def parse_sets(items: list[str]) -> dict[str, Any]:
    """`--set plant.mass_kg=0.8` pairs; values are read as TOML scalars."""
    import tomllib

    from hil.errors import ScenarioError
    out: dict[str, Any] = {}
    for it in items:
        key, sep, value = it.partition("=")
        if not sep or not key:
            raise ScenarioError("--set", it, "expected KEY=VALUE, e.g. plant.mass_kg=0.8")
        try:
            out[key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = value
    return out


def add_bus_args(p: argparse.ArgumentParser, drive: bool = True) -> None:
    p.add_argument("--channel", default="vcan0", help="SocketCAN channel (default vcan0)")
    if drive:
        p.add_argument("--drive", choices=("spawn", "external"), default="spawn",
                       help="spawn: the harness starts the Linux firmware (default); external: "
                       "a drive already on the bus at the node id (it must tick on SENSOR)")
        p.add_argument("--node-id", type=int, default=None,
                       help="the drive's node id (default: the scenario's, 1)")
    # set when the host hands the runs to the VM: the host does the rest
    p.add_argument("--runs-only", action="store_true", help=argparse.SUPPRESS)


def scenario_sets(args: argparse.Namespace) -> dict[str, Any]:
    """--set pairs, and --node-id as scenario.node_id (range-checked by the loader)."""
    sets = parse_sets(getattr(args, "set", []))
    if getattr(args, "node_id", None) is not None:
        sets["scenario.node_id"] = args.node_id
    return sets


def run_where_vcan(args: argparse.Namespace, writable: list[Path]) -> int | None:
    """None where the channel exists or can be made here; else run this same command in
    the VM (runs only) and return its exit code."""
    if os.environ.get("FORCEHIL_IN_VM") == "1" or Path(f"/sys/class/net/{args.channel}").exists():
        return None
    from hil.vcan import choose_mode, exec_command, native_interfaces

    mode, why = choose_mode(4)
    if mode == "native":
        cm = native_interfaces([f"vcan{i}" for i in range(4)])
        cm.__enter__()
        import atexit
        atexit.register(cm.__exit__, None, None, None)
        return None
    if mode == "none":
        from hil.errors import EnvironmentProblemError
        raise EnvironmentProblemError(why)
    for w in writable:
        w.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, "-m", "hil.cli", *sys.argv[1:]]
    if "--runs-only" not in argv:
        argv.append("--runs-only")
    return exec_command(argv, n_interfaces=4, writable=writable)
