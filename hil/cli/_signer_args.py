"""Signer options shared by `hil image build|sign` and `hil keys update`: a key file, an
external signer command or a PKCS#11 token (hil.image.signers)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_signer_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("signer (one of)")
    g.add_argument("--key", type=Path, help="Ed25519 private key file (hil keygen)")
    g.add_argument("--signer-cmd", metavar="CMD",
                   help="external signer: gets the message on stdin, prints the 64-byte "
                        "signature (raw or hex); needs --pubkey")
    g.add_argument("--pkcs11-module", type=Path, metavar="LIB",
                   help="PKCS#11 library (e.g. libsofthsm2.so); needs --pkcs11-token and "
                        "--pkcs11-key, the PIN in $FORCEHIL_PKCS11_PIN")
    g.add_argument("--pkcs11-token", metavar="LABEL")
    g.add_argument("--pkcs11-key", metavar="LABEL")
    g.add_argument("--pubkey", type=Path, help="the signer's public key file (--signer-cmd)")


def signer_from_args(args: argparse.Namespace, required: bool = True):  # -> Signer | None
    from hil.image import ImageError
    from hil.image import signers as sg
    chosen = [n for n in ("key", "signer_cmd", "pkcs11_module") if getattr(args, n) is not None]
    if len(chosen) > 1:
        raise ImageError("give one signer: --key, --signer-cmd or --pkcs11-module")
    if not chosen:
        if required:
            raise ImageError("no signer: pass --key KEYFILE, --signer-cmd CMD --pubkey FILE, "
                             "or --pkcs11-module LIB --pkcs11-token T --pkcs11-key K")
        return None
    if args.key is not None:
        return sg.KeyFileSigner(args.key)
    if args.signer_cmd is not None:
        if args.pubkey is None:
            raise ImageError("--signer-cmd needs --pubkey FILE (its public key)")
        return sg.CommandSigner(args.signer_cmd, args.pubkey)
    if args.pkcs11_token is None or args.pkcs11_key is None:
        raise ImageError("--pkcs11-module needs --pkcs11-token LABEL and --pkcs11-key LABEL")
    return sg.Pkcs11Signer(args.pkcs11_module, args.pkcs11_token, args.pkcs11_key)
