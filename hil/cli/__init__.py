"""The `hil` command line: one module per subcommand, each with add_subparser and a run."""

from __future__ import annotations

import argparse
import importlib
import sys

from protocols.errors import ForcehilError

# One module per subcommand under hil/cli/, each with add_subparser(sub) and a run.
SUBCOMMANDS = [
    "run",
    "suite",
    "validate",
    "sweep",
    "flash",
    "image",
    "keygen",
    "keys",
    "provision",
    "param",
    "trace",
    "analyze",
    "report",
    "compare",
    "drives",
    "design",
]

EXIT_BAD_INPUT = 2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hil", description="forcehil: HIL runs over SocketCAN")
    sub = ap.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"hil.cli.{name}").add_subparser(sub)
    args = ap.parse_args(argv)
    try:
        return int(args.func(args))
    except ForcehilError as e:
        print(f"hil {args.command}: error: {e}", file=sys.stderr)
        return int(getattr(e, "exit_code", EXIT_BAD_INPUT))
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
