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
from dataclasses import dataclass, field
from typing import Any

import can
import can.cli

from hil.errors import HilError

# Exit codes of the bus and drive failures (README: "A drive on the bench").
EXIT_BUS_OPEN = 30
EXIT_NO_DRIVE = 31
EXIT_WRONG_BOARD = 32


class BusOpenError(HilError):
    """The adapter or interface cannot be opened: names the bus and the cause."""

    exit_code = EXIT_BUS_OPEN


class NoDriveError(HilError):
    """Nothing answers at the node id on this bus."""

    exit_code = EXIT_NO_DRIVE


class WrongBoardError(HilError):
    """A drive answers, but it is another board than the rig names."""

    exit_code = EXIT_WRONG_BOARD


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


def _cause(e: BaseException) -> str:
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
        raise BusOpenError(f"cannot open CAN bus {cfg.describe()}: {_cause(e)}") from e
