#!/usr/bin/env python3
"""Compare the host's and the target's step responses (step_response.c): the largest
distance in float32 ulps per signal and configuration; exit 0 only if it is within
--max-ulp (0: bit for bit)."""

from __future__ import annotations

import argparse
import struct
import sys
from pathlib import Path

SIGNALS = ("i_ref", "force_hat", "dist_hat")


def ordered(u: int) -> int:
    """float32 bits -> an integer that counts ulps across zero."""
    return u if u < 0x80000000 else 0x80000000 - (u & 0x7FFFFFFF)


def load(path: Path) -> dict[tuple[int, int], tuple[int, ...]]:
    rows = {}
    for line in path.read_text().splitlines():
        f = line.split()
        if len(f) != 5:
            raise SystemExit(f"{path}: not a step-response line: {line!r}")
        rows[(int(f[0]), int(f[1]))] = tuple(int(x, 16) for x in f[2:])
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("host", type=Path)
    ap.add_argument("target", type=Path)
    ap.add_argument("--max-ulp", type=int, default=0)
    a = ap.parse_args()
    host, target = load(a.host), load(a.target)
    if host.keys() != target.keys() or not host:
        print(f"the two runs have different ticks ({len(host)} vs {len(target)} rows)")
        return 1
    worst = 0
    for cfg in sorted({k[0] for k in host}):
        keys = sorted(k for k in host if k[0] == cfg)
        for s, name in enumerate(SIGNALS):
            d = max(abs(ordered(host[k][s]) - ordered(target[k][s])) for k in keys)
            first = struct.unpack("<f", struct.pack("<I", host[keys[-1]][s]))[0]
            print(f"config {cfg} {name:9s}: {len(keys)} ticks, max {d} ulp "
                  f"(last value {first:.6g})")
            worst = max(worst, d)
    print(f"host and target {'agree bit for bit' if worst == 0 else f'differ by {worst} ulp'}")
    return 0 if worst <= a.max_ulp else 1


if __name__ == "__main__":
    sys.exit(main())
