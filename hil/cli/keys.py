"""`hil keys id|update|push|show`: key ids, signed key updates (revocation), a drive's keys.

    hil keys id keys/release.pub                     # the key id images and updates name
    hil keys update -o rev2.bin --seq 2 --revoke keys/old.pub --key keys/root.key
    hil keys push rev2.bin -i socketcan -c can0      # programming session, SecurityAccess
    hil keys show -i socketcan -c can0               # trusted key ids, revocation list
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli._signer_args import add_signer_args, signer_from_args
from hil.cli._uds_args import add_uds_bus_args, bus_options, report_flash_error


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("keys", help="signing key ids, key updates (revocation), a drive's keys")
    s = p.add_subparsers(dest="keys_command", required=True)
    i = s.add_parser("id", help="print the key id of public (or private) key files")
    i.add_argument("files", type=Path, nargs="+")
    i.set_defaults(func=run_id)
    u = s.add_parser("update", help="make a signed key update (the drive's revocation list)")
    u.add_argument("-o", "--output", type=Path, required=True)
    u.add_argument("--seq", type=int, required=True,
                   help="above the drive's current one (hil keys show)")
    u.add_argument("--revoke", action="append", default=[], metavar="KEY",
                   help="a key id (0x...) or a public key file; repeat; the update must list "
                        "every key the drive has revoked so far")
    board = u.add_mutually_exclusive_group()
    board.add_argument("--board-id", type=lambda t: int(t, 0), default=None)
    board.add_argument("--board", default=None, help="a board of protocols/boards.toml")
    add_signer_args(u)
    u.set_defaults(func=run_update)
    pu = s.add_parser("push", help="send a key update to a drive")
    pu.add_argument("update", type=Path)
    add_uds_bus_args(pu)
    pu.add_argument("--security-master", type=Path, help="master secret of provisioned drives")
    pu.set_defaults(func=run_push)
    sh = s.add_parser("show", help="a drive's trusted key ids and revocation list")
    add_uds_bus_args(sh)
    sh.set_defaults(func=run_show)


def _key_id_of(text: str) -> int:
    from hil import image as img_mod
    if text.lower().startswith("0x"):
        try:
            return int(text, 16)
        except ValueError:
            raise img_mod.ImageError(f"--revoke {text}: not a key id") from None
    return img_mod.key_id(img_mod.load_verify_key(Path(text)).encode())


def run_id(args: argparse.Namespace) -> int:
    from hil import image as img_mod
    for f in args.files:
        print(f"0x{img_mod.key_id(img_mod.load_verify_key(f).encode()):08X}  {f}")
    return 0


def run_update(args: argparse.Namespace) -> int:
    from hil import image as img_mod
    from hil.image import keyupdate
    signer = signer_from_args(args)
    board_id = (img_mod.board_id_of(args.board) if args.board is not None
                else args.board_id if args.board_id is not None else img_mod.DEFAULT_BOARD_ID)
    revoked = [_key_id_of(r) for r in args.revoke]
    raw = keyupdate.make(board_id, args.seq, revoked, signer)
    args.output.write_bytes(raw)
    print(f"{args.output}: key update seq {args.seq}, board 0x{board_id:08X}, revokes "
          f"{', '.join(f'0x{k:08X}' for k in revoked) or 'nothing'}, signed by key "
          f"0x{img_mod.key_id(signer.public_key()):08X}")
    return 0


def _print_state(st) -> None:
    print("trusted keys: " + ", ".join(f"0x{k:08X}" + (" (revoked)" if k in st.revoked else "")
                                       for k in st.trusted))
    print(f"key list seq {st.seq}, revoked: "
          + (", ".join(f"0x{k:08X}" for k in st.revoked) or "none"))


def run_push(args: argparse.Namespace) -> int:
    from hil.errors import HilError
    from hil.flash import security
    from hil.flash.client import push_key_update
    from hil.flash.errors import FlashError
    try:
        raw = args.update.read_bytes()
    except OSError as e:
        raise FlashError(f"{args.update}: cannot read key update: {e.strerror}") from e
    try:
        st = push_key_update(bus_options(args), raw,
                             master=security.load_master(args.security_master),
                             request_timeout_s=args.timeout_s)
    except (FlashError, HilError) as e:
        return report_flash_error("keys push", e)
    _print_state(st)
    return 0


def run_show(args: argparse.Namespace) -> int:
    from hil.errors import HilError
    from hil.flash.client import read_keys
    from hil.flash.errors import FlashError
    from hil.flash.uds import uds_client
    try:
        with uds_client(bus_options(args), request_timeout_s=args.timeout_s) as c:
            st = read_keys(c)
    except (FlashError, HilError) as e:
        return report_flash_error("keys show", e)
    _print_state(st)
    return 0
