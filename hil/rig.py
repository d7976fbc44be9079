"""The bus a drive sits on, in python-can's terms, and opening it with an error a user can
act on.

A bus is what `can.Bus` takes: interface, channel, bitrate, CAN FD and its data bitrate,
bit timing and extra keyword arguments. What the user leaves out comes from python-can's
own configuration (``~/.canrc``, ``can.ini``, ``CAN_INTERFACE``/``CAN_CHANNEL``/
``CAN_BITRATE``), as with python-can's own tools; the command-line options are python-can's
(``can.cli.add_bus_arguments``: ``-i``, ``-c``, ``-b``, ``--fd``, ``--data-bitrate``,
``--timing``, ``--bus-kwargs``).
"""

from __future__ import annotations

import argparse
import errno
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import can.cli

from hil.errors import HilError, RunError

# Exit codes of the bus and drive failures (README: "A drive on the bench").
EXIT_BUS_OPEN = 30
EXIT_NO_DRIVE = 31
EXIT_WRONG_BOARD = 32


class BusOpenError(HilError):
    """The adapter or interface cannot be opened: names the bus and the cause."""

    exit_code = EXIT_BUS_OPEN


class NoDriveError(RunError):
    """Nothing answers at the node id on this bus: a run cannot start."""

    exit_code = EXIT_NO_DRIVE

    def __init__(self, message: str) -> None:
        super().__init__("drive", message)


class WrongBoardError(RunError):
    """A drive answers, but it is another board than the rig names."""

    exit_code = EXIT_WRONG_BOARD

    def __init__(self, message: str) -> None:
        super().__init__("drive", message)


_KEYS = ("interface", "channel", "bitrate", "fd", "data_bitrate", "timing")


@dataclass(frozen=True)
class BusConfig:
    """What the user gave; None or absent: python-can's configuration decides."""

    interface: str | None = None
    channel: str | int | None = None
    bitrate: int | None = None
    fd: bool = False
    data_bitrate: int | None = None
    timing: Any = None
    kwargs: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_namespace(cls, ns: argparse.Namespace) -> BusConfig:
        given = {k: getattr(ns, k) for k in _KEYS if getattr(ns, k, None) is not None}
        return cls(**given, kwargs=dict(getattr(ns, "bus_kwargs", None) or {}))

    def bus_args(self) -> dict[str, Any]:
        """can.Bus keyword arguments: only what was given, the rest is python-can's."""
        out: dict[str, Any] = {k: getattr(self, k) for k in _KEYS
                               if getattr(self, k) not in (None, False)}
        out.update(self.kwargs)
        return out

    def resolved(self) -> dict[str, Any]:
        """The configuration python-can will use: ours over its configuration files."""
        return dict(can.util.load_config(config=self.bus_args()))

    def describe(self) -> str:
        try:
            r = self.resolved()
        except Exception:  # an unreadable configuration: say what was given
            r = self.bus_args()
        return f"{r.get('interface') or '?'}:{r.get('channel', '?')}"


def add_bus_arguments(p: argparse.ArgumentParser) -> None:
    """python-can's bus options (the same flags as its can.logger, can.viewer, ...)."""
    can.cli.add_bus_arguments(p, group_title="bus (python-can; unset: its configuration)")


def describe_error(e: BaseException) -> str:
    """Why a bus did not open, in the words a user can act on."""
    if isinstance(e, OSError) and e.errno == errno.EAFNOSUPPORT:
        return ("this kernel has no SocketCAN (CAN_RAW): use a machine with CAN, or the "
                "harness's VM (`python -m hil.vcan exec -- ...`)")
    if isinstance(e, OSError) and e.errno == errno.ENODEV:
        return "no such network device (ip link shows the CAN interfaces)"
    if isinstance(e, OSError) and e.errno in (errno.EPERM, errno.EACCES):
        return f"permission denied ({e.strerror})"
    if isinstance(e, NameError):  # python-can's ctypes wrappers when the vendor library is absent
        return f"the interface's vendor library is not installed ({e})"
    return str(e) or type(e).__name__


def open_bus(cfg: BusConfig, **extra: Any) -> can.BusABC:
    """can.Bus for cfg (extra: can_filters, receive_own_messages, ...), or BusOpenError."""
    args = cfg.bus_args()
    try:
        cfg.resolved()
    except can.CanInterfaceNotImplementedError as e:
        if cfg.interface is None:
            raise BusOpenError(
                "no bus given: name one with -i/--interface and -c/--channel (python-can's "
                "options), or in python-can's configuration (~/.canrc, can.ini, "
                "CAN_INTERFACE and CAN_CHANNEL)") from e
        raise BusOpenError(f"cannot open CAN bus {cfg.describe()}: {e}") from e
    except Exception as e:
        raise BusOpenError(f"python-can's configuration cannot be read: {e}") from e
    try:
        return can.Bus(**args, **extra)
    except Exception as e:  # every backend has its own: missing library, device, permission
        raise BusOpenError(f"cannot open CAN bus {cfg.describe()}: {describe_error(e)}") from e


# --- the rig: the bus, the node id and whose drive ------------------------------------------
#
# A rig is given in layers, highest first: the command line, a rig file (--rig FILE), the
# scenario's [rig] table; what none of them gives comes from python-can's configuration,
# key by key, as can.util.load_config merges its own sources. Nothing anywhere: SocketCAN
# on vcan0, where the harness spawns its own drive.

DRIVES = ("spawn", "external")
DEFAULT_CHANNEL = "vcan0"

# key: (types, what the error says it must be)
RIG_KEYS: dict[str, tuple[tuple[type, ...], str]] = {
    "interface": ((str,), "a python-can interface name (string)"),
    "channel": ((str, int), "a string or an integer"),
    "bitrate": ((int,), "an integer (bit/s)"),
    "fd": ((bool,), "true or false"),
    "data_bitrate": ((int,), "an integer (bit/s)"),
    "bus_kwargs": ((dict,), "a table of python-can bus arguments"),
    "node_id": ((int,), "an integer"),
    "drive": ((str,), f"one of {', '.join(DRIVES)}"),
    "board_id": ((int,), "an integer (TOML takes hex: 0x46480001)"),
}


def parse_rig_table(path: Path | str, table: Any, prefix: str = "rig") -> dict[str, Any]:
    """The checked keys of a [rig] table (only those given); ScenarioError names the file
    and key of anything unknown or of the wrong type."""
    import protocols
    from hil.errors import ScenarioError

    if not isinstance(table, dict):
        raise ScenarioError(path, prefix, f"must be a table, got {type(table).__name__}")
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        if k not in RIG_KEYS:
            raise ScenarioError(path, key, f"unknown key (known: {', '.join(sorted(RIG_KEYS))})")
        types, want = RIG_KEYS[k]
        if (isinstance(v, bool) and bool not in types) or not isinstance(v, types):
            raise ScenarioError(path, key, f"must be {want}, got {type(v).__name__} {v!r}")
        if k in ("bitrate", "data_bitrate") and v <= 0:
            raise ScenarioError(path, key, f"must be > 0, got {v!r}")
        if k == "node_id" and not protocols.NODE_ID_MIN <= v <= protocols.NODE_ID_MAX:
            raise ScenarioError(path, key, f"must be an integer in [{protocols.NODE_ID_MIN}, "
                                f"{protocols.NODE_ID_MAX}], got {v!r}")
        if k == "drive" and v not in DRIVES:
            raise ScenarioError(path, key, f"must be {want}, got {v!r}")
        if k == "board_id" and not 0 <= v <= 0xFFFFFFFF:
            raise ScenarioError(path, key, f"must be a 32-bit board id, got {v!r}")
        out[k] = dict(v) if k == "bus_kwargs" else v
    return out


def load_rig_file(path: Path) -> dict[str, Any]:
    """A rig file: TOML holding one [rig] table."""
    import tomllib

    from hil.errors import ScenarioError

    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ScenarioError(path, "", f"cannot read: {e.strerror}") from e
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ScenarioError(path, "", f"not valid TOML: {e}") from e
    for k in raw:
        if k != "rig":
            raise ScenarioError(path, k, "unknown key (a rig file holds one table, [rig])")
    if "rig" not in raw:
        raise ScenarioError(path, "rig", "missing table [rig]")
    return parse_rig_table(path, raw["rig"])


def board_id_arg(text: str) -> int:
    """--board-id: hex (0x46480001) or decimal."""
    try:
        v = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not an integer (hex 0x... or decimal): {text!r}") from None
    if not 0 <= v <= 0xFFFFFFFF:
        raise argparse.ArgumentTypeError(f"not a 32-bit board id: {text!r}")
    return v


def add_rig_arguments(p: argparse.ArgumentParser, drive: bool = True) -> None:
    """python-can's bus options, and the rig's: --rig FILE, --node-id, --drive, --board-id."""
    add_bus_arguments(p)
    g = p.add_argument_group("rig (over --rig FILE, over the scenario's [rig]; docs/hardware.md)")
    g.add_argument("--rig", type=Path, default=None, metavar="FILE",
                   help="a rig file: a TOML [rig] table (interface, channel, bitrate, fd, "
                   "data_bitrate, bus_kwargs, node_id, drive, board_id)")
    g.add_argument("--node-id", type=int, default=None,
                   help="the drive's node id (default: the rig's, else the scenario's, 1)")
    if drive:
        g.add_argument("--drive", choices=DRIVES, default=None,
                       help="spawn: the harness starts the Linux firmware (default); external:"
                       " a drive already on the bus at the node id (it must tick on SENSOR)")
        g.add_argument("--board-id", type=board_id_arg, default=None,
                       help="external drive: the board id it must report over UDS (hex or int)")


def rig_layers(ns: argparse.Namespace) -> list[tuple[str, dict[str, Any]]]:
    """(source, keys) of the command line and the --rig file, highest first."""
    cli: dict[str, Any] = {k: getattr(ns, k) for k in
                           ("interface", "channel", "bitrate", "data_bitrate", "timing",
                            "node_id", "drive", "board_id") if getattr(ns, k, None) is not None}
    if getattr(ns, "fd", False):
        cli["fd"] = True
    if getattr(ns, "bus_kwargs", None):
        cli["bus_kwargs"] = dict(ns.bus_kwargs)
    if "node_id" in cli:  # the command line is checked as a rig file is
        parse_rig_table("--node-id", {"node_id": cli["node_id"]}, prefix="")
    layers = [("command line", cli)]
    if getattr(ns, "rig", None) is not None:
        layers.append((str(ns.rig), load_rig_file(ns.rig)))
    return layers


@dataclass(frozen=True)
class Rig:
    """The merged rig: the bus (python-can fills what is None), node id, drive, board."""

    bus: BusConfig
    node_id: int | None = None  # None: the scenario's
    drive: str = "spawn"
    board_id: int | None = None  # external: what the drive must report
    origin: dict[str, str] = field(default_factory=dict, compare=False)  # key: its source

    @classmethod
    def merge(cls, layers: list[tuple[str, dict[str, Any]]]) -> Rig:
        """Key by key, the first layer that gives a key wins; bus_kwargs merge by name."""
        got: dict[str, Any] = {}
        origin: dict[str, str] = {}
        kwargs: dict[str, Any] = {}
        for source, keys in layers:
            for k, v in keys.items():
                origin.setdefault(k, source)
                if k == "bus_kwargs":
                    kwargs = {**v, **kwargs}
                else:
                    got.setdefault(k, v)
        bus = BusConfig(interface=got.get("interface"), channel=got.get("channel"),
                        bitrate=got.get("bitrate"), fd=bool(got.get("fd", False)),
                        data_bitrate=got.get("data_bitrate"), timing=got.get("timing"),
                        kwargs=kwargs)
        return cls(bus, got.get("node_id"), got.get("drive", "spawn"), got.get("board_id"),
                   origin)

    def run_bus(self) -> tuple[str, BusConfig | None]:
        """Where a run goes: a SocketCAN channel (its fast paths; no BusConfig), or another
        python-can bus (its channel's name, and the bus the plant's node and recorder open)."""
        try:
            r = self.bus.resolved()
        except can.CanInterfaceNotImplementedError:
            if self.bus.interface is not None:
                raise BusOpenError(f"cannot open CAN bus {self.bus.describe()}: unknown "
                                   "python-can interface") from None
            # no interface anywhere: SocketCAN, the channel from wherever it was given
            r = dict(can.util.load_config(config={**self.bus.bus_args(),
                                                  "interface": "socketcan"}))
        except Exception as e:
            raise BusOpenError(f"python-can's configuration cannot be read: {e}") from e
        channel = str(r.get("channel") or DEFAULT_CHANNEL)
        return (channel, None) if r.get("interface") == "socketcan" else (channel, self.bus)

    def run_channel(self, what: str) -> str:
        """The SocketCAN channel, for what spawns drives of its own (``what`` names it), or
        BusOpenError for another interface."""
        channel, bus = self.run_bus()
        if bus is not None:
            raise BusOpenError(f"bus {bus.describe()}: {what} runs on SocketCAN only (it "
                               "starts the Linux firmware on its buses); hil run and hil "
                               "suite take any python-can interface")
        return channel

    def check(self) -> None:
        """What a run refuses before anything starts."""
        from hil.errors import ScenarioError

        if self.board_id is not None and self.drive != "external":
            raise ScenarioError(self.origin.get("board_id", "rig"), "board_id",
                                "only for an external drive (drive = external): the "
                                "harness's spawned firmware has no board to check")


def kernel_bitrate(channel: str) -> int | None:
    """The bitrate a SocketCAN controller runs at, as its kernel driver was set
    (``ip -details -json link show``); None for vcan, a controller without bit timing, or
    where iproute2 or the interface is absent (the kernel says nothing then)."""
    import json
    import shutil
    import subprocess

    if not os.path.exists(f"/sys/class/net/{channel}/device"):  # vcan: no device behind it
        return None
    ip = shutil.which("ip") or next(
        (p for p in ("/usr/sbin/ip", "/sbin/ip") if os.access(p, os.X_OK)), None)
    if ip is None:
        return None
    try:
        res = subprocess.run([ip, "-details", "-json", "link", "show", "dev", channel],
                             capture_output=True, text=True, timeout=10, check=False)
        links = json.loads(res.stdout) if res.returncode == 0 else []
    except (OSError, subprocess.TimeoutExpired, json.JSONDecodeError):
        return None
    for link in links:
        info = link.get("linkinfo", {})
        if info.get("info_kind") != "can":  # vcan, vxcan: no wire, no bitrate
            continue
        bitrate = info.get("info_data", {}).get("bittiming", {}).get("bitrate")
        if isinstance(bitrate, int) and bitrate > 0:
            return bitrate
    return None
