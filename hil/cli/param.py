"""`hil param get NAME... | set NAME=VALUE... | dump`: drive parameters over UDS."""

from __future__ import annotations

import argparse

from hil.cli._uds_args import add_uds_bus_args, bus_options, report_flash_error


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("param", help="read or write drive parameters over CAN (UDS)")
    s = p.add_subparsers(dest="param_command", required=True)
    g = s.add_parser("get", help="read parameters")
    g.add_argument("names", nargs="+")
    add_uds_bus_args(g)
    st = s.add_parser("set", help="write parameters (extended session, drive not ENABLED)")
    st.add_argument("pairs", nargs="+", metavar="NAME=VALUE")
    add_uds_bus_args(st)
    d = s.add_parser("dump", help="read every parameter")
    add_uds_bus_args(d)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import protocols
    from hil.errors import HilError
    from hil.flash.errors import FlashError
    from hil.flash.params import read_params_on, write_params_on

    defs = protocols.load_params()
    try:
        if args.param_command == "set":
            values: dict[str, float] = {}
            for pair in args.pairs:
                name, sep, text = pair.partition("=")
                try:
                    values[name] = float(text)
                except ValueError:
                    raise FlashError(f"{pair}: expected NAME=NUMBER") from None
                if not sep:
                    raise FlashError(f"{pair}: expected NAME=VALUE")
            got = write_params_on(bus_options(args), values, args.timeout_s)
        else:
            names = args.names if args.param_command == "get" else None
            got = read_params_on(bus_options(args), names, args.timeout_s)
    except (FlashError, HilError) as e:
        return report_flash_error("param", e)
    for name, v in got.items():
        unit = defs[name].unit
        print(f"{name} = {v:.9g}{'  # ' + unit if unit else ''}")
    return 0
