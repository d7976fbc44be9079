"""Pieces shared by subcommands."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator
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


def add_live_arg(p: argparse.ArgumentParser) -> None:
    from hil.live import DEFAULT_HOST, DEFAULT_PORT

    p.add_argument("--live", nargs="?", const=str(DEFAULT_PORT), default=None,
                   metavar="[HOST:]PORT",
                   help="serve the run's topics to Foxglove as they are written, on "
                   f"ws://HOST:PORT (default {DEFAULT_HOST}:{DEFAULT_PORT}; docs/traces.md)")


@contextlib.contextmanager
def live_server(args: argparse.Namespace) -> Iterator[Any]:
    """The --live server for the command's runs (None without --live); its totals at the end."""
    if getattr(args, "live", None) is None:
        yield None
        return
    from hil.live import LiveServer, parse_address

    server = LiveServer(*parse_address(args.live))
    print(f"live: open Foxglove on {server.url} (Open connection, Foxglove WebSocket)",
          flush=True)
    try:
        yield server
    finally:
        print(server.close().line(), flush=True)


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
    from hil.errors import EnvironmentProblemError
    if mode == "none":
        raise EnvironmentProblemError(why)
    if getattr(args, "live", None) is not None:
        raise EnvironmentProblemError(
            "--live: this kernel has no vcan, so the run would go to the test VM, which has "
            "no network to serve a viewer from; use --mode sil, or a host with vcan")
    for w in writable:
        w.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, "-m", "hil.cli", *sys.argv[1:]]
    if "--runs-only" not in argv:
        argv.append("--runs-only")
    return exec_command(argv, n_interfaces=4, writable=writable)
