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


def add_bus_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--channel", default="vcan0", help="SocketCAN channel (default vcan0)")


def ensure_vcan(args: argparse.Namespace, writable: list[Path]) -> None:
    """Return where the channel exists or can be made here; else rerun this command in the VM."""
    if os.environ.get("FORCEHIL_IN_VM") == "1" or Path(f"/sys/class/net/{args.channel}").exists():
        return
    from hil.vcan import ensure_vcan_or_reexec
    for w in writable:
        w.mkdir(parents=True, exist_ok=True)
    ensure_vcan_or_reexec(["hil.cli", *sys.argv[1:]], n_interfaces=4,
                          writable=[str(w) for w in writable])
