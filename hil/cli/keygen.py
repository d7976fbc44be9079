"""`hil keygen OUT`: a new Ed25519 signing key (OUT, mode 0600) and its public key OUT.pub."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("keygen", help="make an Ed25519 image signing key pair")
    p.add_argument("out", type=Path, help="private key file; the public key goes to OUT.pub")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.add_argument("--security-master", action="store_true",
                   help="make a SecurityAccess master secret (hil provision) instead")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil import image as img_mod
    if args.security_master:
        from hil.flash import security
        out = security.master_keygen(args.out, force=args.force)
        print(f"security master secret {out} (keep it out of any repository; in a CI secret "
              "store, point $FORCEHIL_SECURITY_MASTER_FILE at it)")
        return 0
    priv, pub = img_mod.keygen(args.out, force=args.force)
    print(f"private key {priv} (keep it out of any repository), public key {pub}")
    print("build the firmware to trust it: cmake -DFORCEHIL_PUBKEY_FILE=" + str(pub))
    return 0
