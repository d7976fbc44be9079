"""Pieces shared by subcommands."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hil.modes import RunTarget
    from hil.rig import Rig
    from hil.scenario import Scenario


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
    """The rig's options (hil.rig.add_rig_arguments): python-can's bus flags, --rig FILE,
    --node-id and, where the command meets a drive, --drive and --board-id."""
    from hil.rig import add_rig_arguments
    add_rig_arguments(p, drive=drive)
    # set when the host hands the runs to the VM: the host does the rest
    p.add_argument("--runs-only", action="store_true", help=argparse.SUPPRESS)


def rig_of(args: argparse.Namespace, scn: Scenario | None = None) -> Rig:
    """The rig of a run: the command line over --rig FILE over the scenario's [rig] (over
    python-can's configuration, which fills the bus when it is opened)."""
    from hil.rig import Rig, rig_layers

    layers = rig_layers(args)
    if scn is not None and scn.rig:
        layers.append((str(scn.path), scn.rig))
    rig = Rig.merge(layers)
    rig.check()
    return rig


def run_target(args: argparse.Namespace, scn: Scenario | None = None,
               mode: str = "lockstep") -> RunTarget:
    """A RunTarget from the rig; BusOpenError (exit 30) for a bus that cannot be named."""
    from hil.modes import RunTarget

    rig = rig_of(args, scn)
    if mode == "sil":  # the C core in process: no bus
        return RunTarget(mode, node_id=rig.node_id)
    channel, bus = rig.run_bus()
    return RunTarget(mode, channel, rig.drive, rig.node_id, bus=bus,
                     expect_board_id=rig.board_id)


def rig_argv(args: argparse.Namespace) -> list[str]:
    """The rig's options as given, for a `hil run` of this command's (compare's HIL run)."""
    from hil.errors import ScenarioError

    if getattr(args, "timing", None) is not None:
        raise ScenarioError("--timing", "", "not passed on to the HIL run: give the "
                            "bitrate, or the timing in python-can's configuration")
    out: list[str] = []
    for flag, key in (("-i", "interface"), ("-c", "channel"), ("-b", "bitrate"),
                      ("--data-bitrate", "data_bitrate"), ("--rig", "rig"),
                      ("--node-id", "node_id"), ("--drive", "drive"),
                      ("--board-id", "board_id")):
        if getattr(args, key, None) is not None:
            out += [flag, str(getattr(args, key))]
    if getattr(args, "fd", False):
        out.append("--fd")
    if getattr(args, "bus_kwargs", None):
        out += ["--bus-kwargs", *(f"{k}={v}" for k, v in args.bus_kwargs.items())]
    return out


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
    """--set pairs (--node-id is the rig's: run_target)."""
    return parse_sets(getattr(args, "set", []))


def check_bus_bitrate(scenarios: list[Scenario], target: RunTarget, *,
                      realtime: bool) -> None:
    """The bitrate check against the bus ``target`` (a RunTarget) runs on, before anything
    is started: a SocketCAN controller's own bitrate from its kernel (vcan has none), or
    the bitrate another python-can interface is opened at (the rig's, or python-can's
    configuration's; none given: the adapter's own, which cannot be read, so unchecked)."""
    from hil.rig import kernel_bitrate
    from hil.scenario import check_bus_bitrate as check

    if not scenarios:
        return
    if target.bus is None:
        channel, bitrate, source = target.channel, kernel_bitrate(target.channel), \
            "from its kernel"
    else:
        try:
            r = target.bus.resolved()
        except Exception:  # refused with its own message where the bus is opened
            return
        channel, bitrate, source = str(r.get("channel", target.channel)), r.get("bitrate"), \
            "as the rig opens it"
    if not isinstance(bitrate, int) or bitrate <= 0:
        return
    for scn in scenarios:
        check(scn, channel, bitrate, realtime=realtime, source=source)


def run_where_vcan(args: argparse.Namespace, writable: list[Path], channel: str) -> int | None:
    """None where the channel exists or can be made here; else run this same command in
    the VM (runs only) and return its exit code."""
    if os.environ.get("FORCEHIL_IN_VM") == "1" or Path(f"/sys/class/net/{channel}").exists():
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
