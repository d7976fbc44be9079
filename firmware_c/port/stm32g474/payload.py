#!/usr/bin/env python3
"""Assemble an application payload: the copies linked for slot A and slot B at the payload
offsets of board.h (BOARD_APP_PAD, then BOARD_APP_MAX apart), so that one image runs from
whichever slot the drive downloads it into."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path


def board_define(text: str, name: str) -> int:
    m = re.search(rf"#define {name} (0x[0-9A-Fa-f]+|\d+)", text)
    if m is None:
        raise SystemExit(f"board.h: no #define {name}")
    return int(m.group(1), 0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--board-h", type=Path, required=True)
    ap.add_argument("copy_a", type=Path)
    ap.add_argument("copy_b", type=Path)
    ap.add_argument("-o", "--output", type=Path, required=True)
    a = ap.parse_args()
    board = a.board_h.read_text()
    pad, stride = board_define(board, "BOARD_APP_PAD"), board_define(board, "BOARD_APP_MAX")
    copies = [a.copy_a.read_bytes(), a.copy_b.read_bytes()]
    for path, c in zip((a.copy_a, a.copy_b), copies, strict=False):
        if len(c) > stride:
            print(f"{path}: {len(c)} bytes, more than BOARD_APP_MAX ({stride})", file=sys.stderr)
            return 1
    out = bytes(pad) + copies[0] + b"\xff" * (stride - len(copies[0])) + copies[1]
    a.output.write_bytes(out)
    print(f"{a.output}: {len(out)} bytes (copies of {len(copies[0])} and {len(copies[1])})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
