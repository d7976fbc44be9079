"""`hil flash IMAGE`: flash a signed image into a drive over UDS (exit codes: README)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli._uds_args import add_uds_bus_args, bus_options, report_flash_error


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("flash", help="flash a firmware image over CAN (UDS)")
    p.add_argument("image", type=Path)
    add_uds_bus_args(p)
    p.add_argument("--boot-timeout-s", type=float, default=30.0,
                   help="how long to wait for the new version after the reset (default 30 s)")
    p.add_argument("--skip-local-checks", action="store_true",
                   help="send the image even if its header is wrong here (tests the drive)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--security-master", type=Path,
                   help="master secret of provisioned drives (default "
                        "$FORCEHIL_SECURITY_MASTER_FILE)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil import image as img_mod
    from hil.errors import HilError
    from hil.flash import security
    from hil.flash.client import flash_image, text_progress
    from hil.flash.errors import FlashError

    image = img_mod.read(args.image)
    try:
        rep = flash_image(bus_options(args), image,
                          master=security.load_master(args.security_master),
                          local_checks=not args.skip_local_checks,
                          progress=None if args.no_progress else text_progress(),
                          request_timeout_s=args.timeout_s, boot_timeout_s=args.boot_timeout_s)
    except (FlashError, HilError) as e:
        return report_flash_error("flash", e)
    print(f"flashed {args.image}: {rep.old.version} -> {rep.new.version} (slot "
          f"{'-AB'[rep.new.running_slot]}), {rep.image_bytes} bytes in {rep.blocks} blocks, "
          f"transfer {rep.transfer_s:.2f} s, total {rep.total_s:.2f} s; ISO-TP: {rep.transport}")
    return 0
