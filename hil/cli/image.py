"""`hil image build|inspect`: wrap a firmware file into a signed image; print and verify one."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("image", help="build or inspect firmware images")
    s = p.add_subparsers(dest="image_command", required=True)
    b = s.add_parser("build", help="wrap a firmware file into a signed image")
    b.add_argument("payload", type=Path, help="the firmware file, e.g. build/fw/forcehil-fw")
    b.add_argument("-o", "--output", type=Path, required=True)
    b.add_argument("--version", required=True, help="X.Y.Z (the payload's own version)")
    b.add_argument("--key", type=Path, help="Ed25519 private key file (hil keygen)")
    b.add_argument("--unsigned", action="store_true", help="no signature (drives refuse it)")
    board = b.add_mutually_exclusive_group()
    board.add_argument("--board-id", type=lambda s: int(s, 0), default=None,
                       help="board/variant id (default 0x46480001)")
    board.add_argument("--board", default=None,
                       help="a board of protocols/boards.toml, e.g. stm32g474 (its payload: "
                            "build/mcu/forcehil-app.bin from `make mcu`)")
    b.add_argument("--rollback-counter", type=int, default=0)
    b.set_defaults(func=run_build)
    i = s.add_parser("inspect", help="print an image header and verify it")
    i.add_argument("image", type=Path)
    i.add_argument("--pubkey", type=Path, help="verify the signature with this public key")
    i.add_argument("--board-id", type=lambda s: int(s, 0), default=None)
    i.set_defaults(func=run_inspect)


def run_build(args: argparse.Namespace) -> int:
    from hil import image as img_mod
    if args.key is None and not args.unsigned:
        raise img_mod.ImageError("image build: pass --key KEYFILE (or --unsigned)")
    try:
        payload = args.payload.read_bytes()
    except OSError as e:
        raise img_mod.ImageError(f"{args.payload}: cannot read payload: {e.strerror}") from e
    key = None if args.unsigned else img_mod.load_signing_key(args.key)
    board_id = (img_mod.board_id_of(args.board) if args.board is not None
                else args.board_id if args.board_id is not None else img_mod.DEFAULT_BOARD_ID)
    img = img_mod.build(payload, args.version, key, board_id=board_id,
                        rollback_counter=args.rollback_counter)
    args.output.write_bytes(img.to_bytes())
    print(f"{args.output}: version {img.header.version}, {len(payload)} payload bytes, "
          f"{'signed' if key else 'UNSIGNED'}")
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
    print(f"  signature         {h.signature.hex() if h.signed else '(none)'}")
    key = img_mod.load_verify_key(args.pubkey) if args.pubkey else None
    checks = img_mod.verify(img, key, args.board_id)
    for c in checks:
        print(f"  {'ok  ' if c.ok else 'FAIL'} {c.name}: {c.detail}")
    return 0 if all(c.ok for c in checks) else 1
