"""``python -m hil.vcan {exec,prepare,check}``: see :mod:`hil.vcan`."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from hil.vcan import VcanEnvironmentError, choose_mode, exec_command, last_run, prepare
from hil.vcan.vm import DEFAULT_CAN_BITRATE


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m hil.vcan",
        description="Run commands where vcan interfaces exist: natively, or in a QEMU VM.",
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("exec", help="run CMD with vcan0..vcanN-1 present; exit with its code")
    e.add_argument("--interfaces", "-n", type=int, default=4, metavar="N")
    e.add_argument(
        "--can-controllers",
        type=int,
        default=0,
        metavar="N",
        help="also N emulated SJA1000 controllers (QEMU's kvaser_pci) on one emulated bus, "
        "driven by the guest's own drivers, up as can0..canN-1 (VM only)",
    )
    e.add_argument(
        "--can-bitrate",
        type=int,
        default=DEFAULT_CAN_BITRATE,
        metavar="BPS",
        help=f"their bitrate (default {DEFAULT_CAN_BITRATE})",
    )
    e.add_argument(
        "--writable",
        "-w",
        action="append",
        default=[],
        type=Path,
        metavar="DIR",
        help="a directory the command may write (VM mode; cwd always is)",
    )
    e.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="S",
        help="kill the command (and VM) after S seconds, boot included",
    )
    e.add_argument(
        "--boot-time", action="store_true", help="print the VM boot time to stderr afterwards"
    )
    e.add_argument("command", nargs=argparse.REMAINDER, help="-- CMD ARGS...")
    sub.add_parser("prepare", help="fetch and cache the VM kernel, build the initramfs")
    c = sub.add_parser("check", help="print which mode would be used and why")
    c.add_argument("--interfaces", "-n", type=int, default=4, metavar="N")
    return p


def _term(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _term)
    try:
        if args.cmd == "prepare":
            t0 = time.monotonic()
            img = prepare()
            print(f"kernel {img.kernel_release}: {img.kernel}")
            print(f"initramfs: {img.initramfs}")
            print(f"ready in {time.monotonic() - t0:.1f} s")
            return 0
        if args.cmd == "check":
            mode, why = choose_mode(args.interfaces)
            print(f"{mode}: {why}")
            return 0 if mode != "none" else 1
        command = list(args.command)
        if command[:1] == ["--"]:
            command = command[1:]
        if not command:
            print(
                "python -m hil.vcan exec: no command given (use: exec [...] -- CMD ARGS)",
                file=sys.stderr,
            )
            return 2
        rc = exec_command(
            command,
            n_interfaces=args.interfaces,
            writable=args.writable,
            timeout_s=args.timeout,
            can_controllers=args.can_controllers,
            can_bitrate=args.can_bitrate,
        )
        if args.boot_time and last_run.boot_s is not None:
            print(
                f"hil.vcan: VM boot {last_run.boot_s:.2f} s, total {last_run.total_s:.2f} s",
                file=sys.stderr,
            )
        return rc
    except VcanEnvironmentError as exc:
        print(f"hil.vcan: {exc}", file=sys.stderr)
        return 2 if args.cmd != "exec" else 125
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
