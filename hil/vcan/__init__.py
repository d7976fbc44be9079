"""vcan interfaces for the HIL runs: on the host's kernel where it has CAN, else in a VM.

Entry points:

- ``python -m hil.vcan exec [--interfaces N] [--writable DIR]... -- CMD ARGS...``
- ``python -m hil.vcan prepare`` / ``python -m hil.vcan check``
- :func:`exec_command`, :func:`ensure_vcan_or_reexec`, :func:`run_in_vm`,
  :func:`native_interfaces`, :func:`native_vcan_available`, :func:`prepare`.

Environment: ``FORCEHIL_VCAN_MODE`` = ``auto`` (default), ``native`` or ``vm``;
``FORCEHIL_IN_VM=1`` is set inside the VM; ``FORCEHIL_VM_CACHE`` moves the kernel cache;
``FORCEHIL_VM_DEBUG=1`` shows the guest's console and kernel messages on stderr.
``exec --can-controllers N`` adds N emulated SJA1000 controllers on one emulated bus (VM
only), up as can0..can{N-1}; the command then sees ``FORCEHIL_CAN_CONTROLLERS=N`` and
``FORCEHIL_CAN_BITRATE``.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import re
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from hil import paths
from hil.vcan.errors import VcanEnvironmentError
from hil.vcan.native import (
    can_sockets_available,
    interface_is_can,
    native_interfaces,
    native_vcan_available,
)
from hil.vcan.vm import (
    DEFAULT_CAN_BITRATE,
    check_can_controllers,
    last_run,
    missing_host_packages,
    prepare,
    run_in_vm,
)

__all__ = [
    "VcanEnvironmentError",
    "choose_mode",
    "ensure_vcan_or_reexec",
    "exec_command",
    "in_vm",
    "interface_names",
    "last_run",
    "native_interfaces",
    "native_vcan_available",
    "passthrough_env",
    "prepare",
    "project_root",
    "run_in_vm",
    "vm_dirs",
]

MODE_ENV = "FORCEHIL_VCAN_MODE"
IN_VM_ENV = "FORCEHIL_IN_VM"
# set for the command when the VM was asked for emulated controllers: a test that needs
# them fails where they were asked for and are absent
CAN_CONTROLLERS_ENV = "FORCEHIL_CAN_CONTROLLERS"
CAN_BITRATE_ENV = "FORCEHIL_CAN_BITRATE"

_PASS_NAMES = {
    "PATH",
    "VIRTUAL_ENV",
    "PYTHONPATH",
    "HOME",
    "LANG",
    "LANGUAGE",
    "TERM",
    "TZ",
    "CI",
    "NO_COLOR",
    "FORCE_COLOR",
    "COLUMNS",
    "USER",
    "LOGNAME",
}
_PASS_PREFIXES = ("FORCEHIL_", "PYTEST_", "PYTHON", "LC_", "OPENBLAS_", "PYENV_")


def in_vm() -> bool:
    """True inside the vcan VM."""
    return os.environ.get(IN_VM_ENV) == "1"


def interface_names(n: int) -> list[str]:
    return [f"vcan{i}" for i in range(n)]


def project_root() -> Path:
    """The repository root (the folder that holds the ``hil`` package)."""
    return Path(__file__).resolve().parents[2]


def passthrough_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment handed to a command in the VM: the variables that matter here."""
    env = {
        k: v
        for k, v in os.environ.items()
        if (k in _PASS_NAMES or k.startswith(_PASS_PREFIXES)) and k not in ("PYTHONHOME",)
    }
    env.setdefault("PATH", "/usr/local/bin:/usr/bin:/bin:/usr/local/sbin:/usr/sbin:/sbin")
    env.setdefault("HOME", str(Path.home()))
    env[IN_VM_ENV] = "1"
    if extra:
        env.update(extra)
    return env


def vm_dirs(cwd: Path, writable: Sequence[Path] = ()) -> tuple[list[Path], list[Path]]:
    """(writable, readonly) directories for a VM run of this project from ``cwd``.

    Writable: ``cwd``, ``writable`` and the project's build dir (created). Read-only extras:
    the interpreter's prefixes, the virtualenv, PYTHONPATH entries and the project root,
    where they lie below /tmp (which the guest replaces by a tmpfs).
    """
    build = paths.build_root()
    try:
        build.mkdir(exist_ok=True)
        wdirs = [cwd, *writable, build]
    except OSError:
        wdirs = [cwd, *writable]
    ro: list[Path] = [
        Path(sys.prefix),
        Path(sys.base_prefix),
        project_root(),
        Path(os.path.realpath(sys.executable)).parent,
    ]
    if os.environ.get("VIRTUAL_ENV"):
        ro.append(Path(os.environ["VIRTUAL_ENV"]))
    ro += [Path(p) for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    ro = [p for p in ro if p.is_dir() and Path(os.path.realpath(p)).is_relative_to("/tmp")]
    return wdirs, ro


def choose_mode(n_interfaces: int = 1) -> tuple[str, str]:
    """("native" | "vm" | "none", why) for running with vcan0..vcan{n-1} here."""
    names = interface_names(n_interfaces)
    mode = os.environ.get(MODE_ENV, "auto").strip().lower() or "auto"
    if mode not in ("auto", "native", "vm"):
        return "none", f"{MODE_ENV}={mode!r} is not one of auto, native, vm"
    if in_vm():
        if all(interface_is_can(n) for n in names) and can_sockets_available():
            return "native", f"inside the vcan VM ({IN_VM_ENV}=1), {', '.join(names)} exist"
        return "none", f"inside the vcan VM but {', '.join(names)} do not all exist"
    if mode != "vm":
        if all(interface_is_can(n) for n in names) and can_sockets_available():
            return "native", f"{', '.join(names)} exist on this kernel"
        if native_vcan_available(names):
            return "native", "this kernel has vcan and this process may create interfaces"
        if mode == "native":
            return "none", (
                f"{MODE_ENV}=native but 'ip link add dev vcan0 type vcan' fails here "
                "(no CONFIG_CAN_VCAN, or no CAP_NET_ADMIN)"
            )
    missing = missing_host_packages()
    why = "this kernel cannot create vcan interfaces" if mode == "auto" else f"{MODE_ENV}=vm"
    if missing:
        return "none", (
            f"{why}, and the VM needs: {', '.join(missing)} "
            "(apt-get update && apt-get install -y qemu-system-x86 busybox-static)"
        )
    return "vm", f"{why}; a QEMU VM with Debian's kernel provides them"


def _rc_of(returncode: int) -> int:
    return 128 - returncode if returncode < 0 else returncode


def exec_command(
    argv: list[str],
    *,
    n_interfaces: int = 4,
    writable: Sequence[Path] = (),
    timeout_s: float | None = None,
    cwd: Path | None = None,
    can_controllers: int = 0,
    can_bitrate: int = DEFAULT_CAN_BITRATE,
) -> int:
    """Run ``argv`` where vcan0..vcan{n-1} exist (natively or in the VM); return its exit code.

    ``can_controllers`` > 0: in the VM always (the controllers are QEMU's), with
    can0..can{N-1} up at ``can_bitrate`` beside the vcans.
    """
    cwd = cwd or Path.cwd()
    check_can_controllers(can_controllers, can_bitrate)
    if can_controllers and in_vm():
        raise VcanEnvironmentError("--can-controllers: already inside the VM")
    mode, why = choose_mode(n_interfaces)
    if can_controllers and mode != "none":
        if os.environ.get(MODE_ENV, "").strip().lower() == "native":
            raise VcanEnvironmentError(
                "--can-controllers needs the VM (its controllers are QEMU's), "
                f"but {MODE_ENV}=native"
            )
        missing = missing_host_packages()
        if missing:
            raise VcanEnvironmentError(
                f"--can-controllers needs the VM, which needs: {', '.join(missing)}"
            )
        mode = "vm"
    if mode == "none":
        raise VcanEnvironmentError(why)
    if mode == "native":
        with native_interfaces(interface_names(n_interfaces)):
            proc = subprocess.Popen(argv, cwd=cwd)
            try:
                return _rc_of(proc.wait(timeout=timeout_s))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                raise VcanEnvironmentError(
                    f"{argv[0]} did not finish within {timeout_s} s (killed)"
                ) from None
            finally:
                if proc.poll() is None:
                    proc.terminate()
                    try:
                        proc.wait(5)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()
    wdirs, ro = vm_dirs(cwd, writable)
    return run_in_vm(
        list(argv),
        cwd=cwd,
        writable=wdirs,
        readonly=ro,
        env=passthrough_env(
            {CAN_CONTROLLERS_ENV: str(can_controllers), CAN_BITRATE_ENV: str(can_bitrate)}
            if can_controllers
            else None
        ),
        n_interfaces=n_interfaces,
        timeout_s=timeout_s,
        can_controllers=can_controllers,
        can_bitrate=can_bitrate,
    )


_held: list[contextlib.AbstractContextManager[list[str]]] = []


def _release_held() -> None:
    while _held:
        _held.pop().__exit__(None, None, None)


def ensure_vcan_or_reexec(
    argv: list[str], n_interfaces: int, writable: Sequence[Path] = ()
) -> None:
    """Return if vcan0..vcan{n-1} exist here (creating them natively if possible); else re-run.

    ``argv`` is what follows ``python -m``: the module and its arguments, e.g.
    ``["hil", "run", "suite.toml"]``. Without native vcan this runs
    ``sys.executable -m *argv`` inside the VM (cwd and ``writable`` writable) and exits
    with its code; it never returns then. Inside the VM it only checks. Interfaces created
    natively here are deleted when this process exits.
    """
    names = interface_names(n_interfaces)
    mode, why = choose_mode(n_interfaces)
    if mode == "native":
        missing = [n for n in names if not interface_is_can(n)]
        if missing:
            cm = native_interfaces(missing)
            cm.__enter__()
            if not _held:
                atexit.register(_release_held)
            _held.append(cm)
        return
    if mode == "none" or in_vm():
        raise VcanEnvironmentError(why)
    if not argv or not re.fullmatch(r"[\w.]+", argv[0]):
        raise ValueError(f"argv must start with a module name, got {argv[:1]}")
    rc = exec_command([sys.executable, "-m", *argv], n_interfaces=n_interfaces, writable=writable)
    sys.exit(rc)
