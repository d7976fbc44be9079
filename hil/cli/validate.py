"""`hil validate FILE...`: check scenario and suite files without running anything."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("validate", help="check scenario or suite files")
    p.add_argument("files", type=Path, nargs="+")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.scenario import load_scenario
    from hil.suite import load_suite

    for f in args.files:
        if f.name == "suite.toml":
            s = load_suite(f)
            print(f"{f}: suite {s.name}: {len(s.scenarios)} scenarios, {len(s.checks)} checks")
        else:
            sc = load_scenario(f)
            print(f"{f}: scenario {sc.name}: {sc.n_ticks} ticks, {len(sc.specs)} specs")
            for note in sc.notes:
                print(f"{f}: note: {note}")
    return 0
