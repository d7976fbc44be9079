"""vcan interfaces on the host's own kernel, where it has CAN (``modprobe vcan``)."""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
from collections.abc import Iterator
from pathlib import Path

from hil.vcan.errors import VcanEnvironmentError

ARPHRD_CAN = 280
TXQUEUELEN = 10000
_SYS_NET = Path("/sys/class/net")


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    ip = shutil.which("ip") or "/sbin/ip"
    return subprocess.run([ip, *args], capture_output=True, text=True, check=False)


def interface_is_can(name: str) -> bool:
    """True if network interface ``name`` exists and is a CAN interface (vcan, can0, ...)."""
    try:
        return int((_SYS_NET / name / "type").read_text().strip()) == ARPHRD_CAN
    except (OSError, ValueError):
        return False


def can_sockets_available() -> bool:
    """True if this kernel lets us open a raw PF_CAN socket (CONFIG_CAN and can-raw present)."""
    if not hasattr(socket, "AF_CAN"):
        return False
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError:
        return False
    return True


def _can_create_vcan() -> bool:
    if shutil.which("ip") is None and not Path("/sbin/ip").exists():
        return False
    probe = f"fhprobe{os.getpid() % 100000}"
    if _ip("link", "add", "dev", probe, "type", "vcan").returncode != 0:
        return False
    _ip("link", "delete", "dev", probe)
    return True


def native_vcan_available(names: list[str] | None = None) -> bool:
    """Can this process have the vcan interfaces ``names`` (default: ``["vcan0"]``) on this kernel?

    True if they all exist already as CAN interfaces and PF_CAN sockets open, or if this
    process may create vcan interfaces (``ip link add ... type vcan`` works; the probe
    interface is deleted at once).
    """
    wanted = names if names is not None else ["vcan0"]
    if not can_sockets_available():
        # The vcan module may still be loadable: creating an interface autoloads it.
        if not _can_create_vcan():
            return False
        return can_sockets_available()
    if all(interface_is_can(n) for n in wanted):
        return True
    return _can_create_vcan()


def _set_up(name: str) -> None:
    res = _ip("link", "set", "dev", name, "up")
    if res.returncode != 0:
        raise VcanEnvironmentError(f"cannot bring up {name}: {res.stderr.strip()}")
    # A long transmit queue avoids ENOBUFS at tens of thousands of frames per second.
    _ip("link", "set", "dev", name, "txqueuelen", str(TXQUEUELEN))


@contextlib.contextmanager
def native_interfaces(names: list[str]) -> Iterator[list[str]]:
    """Create the vcan interfaces ``names`` (up, long txqueue) for the duration of the block.

    Interfaces that exist already are reused and left as they are; the ones created here
    are deleted on every exit path (exceptions, KeyboardInterrupt, SystemExit).
    """
    created: list[str] = []
    try:
        for name in names:
            if interface_is_can(name):
                continue
            res = _ip("link", "add", "dev", name, "type", "vcan")
            if res.returncode != 0:
                raise VcanEnvironmentError(
                    f"cannot create {name} ('ip link add dev {name} type vcan': "
                    f"{res.stderr.strip() or 'failed'}); this kernel needs CONFIG_CAN_VCAN "
                    "('modprobe vcan') and this process CAP_NET_ADMIN, or use the VM mode"
                )
            created.append(name)
            _set_up(name)
        yield list(names)
    finally:
        for name in reversed(created):
            _ip("link", "delete", "dev", name)
