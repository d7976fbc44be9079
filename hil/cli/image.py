"""`hil image build|sign|inspect`: wrap a firmware file into a signed image, sign one (key
file, external command, PKCS#11 token), print and verify one."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli._signer_args import add_signer_args, signer_from_args


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("image", help="build or inspect firmware images")
    s = p.add_subparsers(dest="image_command", required=True)
    b = s.add_parser("build", help="wrap a firmware file into a signed image")
    b.add_argument("payload", type=Path, help="the firmware file, e.g. build/fw/forcehil-fw")
    b.add_argument("-o", "--output", type=Path, required=True)
    b.add_argument("--version", required=True, help="X.Y.Z (the payload's own version)")
    add_signer_args(b)
    b.add_argument("--unsigned", action="store_true",
                   help="no signature (drives refuse it; sign it later with `hil image sign`)")
    board = b.add_mutually_exclusive_group()
    board.add_argument("--board-id", type=lambda s: int(s, 0), default=None,
                       help="board/variant id (default 0x46480001)")
    board.add_argument("--board", default=None,
                       help="a board of protocols/boards.toml, e.g. stm32g474 (its payload: "
                            "build/mcu/forcehil-app.bin from `make mcu`)")
    b.add_argument("--rollback-counter", type=int, default=0)
    b.set_defaults(func=run_build)
    sg = s.add_parser("sign", help="sign an image (sets its key id and signature)")
    sg.add_argument("image", type=Path)
    sg.add_argument("-o", "--output", type=Path, help="default: sign IMAGE in place")
    add_signer_args(sg)
    sg.set_defaults(func=run_sign)
    i = s.add_parser("inspect", help="print an image header and verify it")
    i.add_argument("image", type=Path)
    i.add_argument("--pubkey", type=Path, help="verify the signature with this public key")
    i.add_argument("--board-id", type=lambda s: int(s, 0), default=None)
    i.set_defaults(func=run_inspect)


def run_build(args: argparse.Namespace) -> int:
    from hil import image as img_mod
    signer = signer_from_args(args, required=not args.unsigned)
    if args.unsigned and signer is not None:
        raise img_mod.ImageError("image build: --unsigned and a signer: give one of them")
    try:
        payload = args.payload.read_bytes()
    except OSError as e:
        raise img_mod.ImageError(f"{args.payload}: cannot read payload: {e.strerror}") from e
    key = signer
    board_id = (img_mod.board_id_of(args.board) if args.board is not None
                else args.board_id if args.board_id is not None else img_mod.DEFAULT_BOARD_ID)
    img = img_mod.build(payload, args.version, key, board_id=board_id,
                        rollback_counter=args.rollback_counter)
    args.output.write_bytes(img.to_bytes())
    print(f"{args.output}: version {img.header.version}, {len(payload)} payload bytes, "
          f"{f'signed by key 0x{img.header.key_id:08X}' if key else 'UNSIGNED'}")
    return 0


def run_sign(args: argparse.Namespace) -> int:
    from hil import image as img_mod
    signer = signer_from_args(args)
    img = img_mod.read(args.image)
    img_mod.sign(img, signer)
    out = args.output if args.output is not None else args.image
    out.write_bytes(img.to_bytes())
    print(f"{out}: version {img.header.version}, signed by key 0x{img.header.key_id:08X} "
          f"({signer.description})")
    return 0


def run_inspect(args: argparse.Namespace) -> int:
    from hil import image as img_mod
    img = img_mod.read(args.image)
    h = img.header
    print(f"{args.image}")
    print(f"  magic             0x{h.magic:08X}")
    print(f"  header_version    {h.header_version} ({h.header_size} bytes)")
    print(f"  board_id          0x{h.board_id:08X}")
    print(f"  version           {h.version}")
    print(f"  rollback_counter  {h.rollback_counter}")
    print(f"  payload_len       {h.payload_len}")
    print(f"  payload_sha256    {h.payload_sha256.hex()}")
    print(f"  key_id            0x{h.key_id:08X}")
    print(f"  signature         {h.signature.hex() if h.signed else '(none)'}")
    key = img_mod.load_verify_key(args.pubkey) if args.pubkey else None
    checks = img_mod.verify(img, key, args.board_id)
    for c in checks:
        print(f"  {'ok  ' if c.ok else 'FAIL'} {c.name}: {c.detail}")
    return 0 if all(c.ok for c in checks) else 1
