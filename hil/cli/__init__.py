"""The `hil` command line: one module per subcommand, each with add_subparser and a run."""

from __future__ import annotations

import argparse
import sys

from hil.cli import run as run_cmd
from hil.cli import suite as suite_cmd
from hil.cli import validate as validate_cmd
from hil.errors import HilError

EXIT_BAD_INPUT = 2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hil", description="forcehil: HIL runs over SocketCAN")
    sub = ap.add_subparsers(dest="command", required=True)
    for mod in (run_cmd, suite_cmd, validate_cmd):
        mod.add_subparser(sub)
    args = ap.parse_args(argv)
    try:
        return int(args.func(args))
    except HilError as e:
        print(f"hil {args.command}: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
