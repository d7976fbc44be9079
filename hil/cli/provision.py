"""`hil provision`: give a drive its own SecurityAccess secret, once (hil.flash.security).

    hil keygen --security-master keys/sa-master     # once: the master secret (0600)
    hil provision --security-master keys/sa-master -i socketcan -c can0 --node-id 2
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli._uds_args import add_uds_bus_args, bus_options, report_flash_error


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("provision", help="write a drive's device id and SecurityAccess secret "
                                         "(once)")
    p.add_argument("--security-master", type=Path,
                   help="master secret file (default $FORCEHIL_SECURITY_MASTER_FILE); the "
                        "drive's secret is derived from it and the device id")
    p.add_argument("--device-id", help="32 hex digits (default: random)")
    add_uds_bus_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.errors import HilError
    from hil.flash import security
    from hil.flash.errors import FlashError
    try:
        master = security.load_master(args.security_master)
        if master is None:
            raise FlashError("provision: no master secret: pass --security-master FILE or set "
                             f"${security.MASTER_ENV} (hil keygen --security-master FILE)")
        dev = None
        if args.device_id is not None:
            try:
                dev = bytes.fromhex(args.device_id)
            except ValueError:
                raise FlashError(f"--device-id {args.device_id}: not hex") from None
        opts = bus_options(args)
        got = security.provision(opts, master, dev, args.timeout_s)
    except (FlashError, HilError) as e:
        return report_flash_error("provision", e)
    print(f"provisioned node {opts.node_id}: device id {got.device_id.hex()}; its secret is "
          "derived from the master secret and cannot be read back")
    return 0
