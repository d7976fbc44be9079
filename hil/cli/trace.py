"""`hil trace ...`: look into a run's MCAP trace: info, verify, plot, export, diff, check,
recover. Exit codes: 0 fine, 1 problems found / specs fail / outside tolerance,
2 unreadable input (the message names the file)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("trace", help="inspect, check and repair MCAP traces",
                       description=__doc__)
    ts = p.add_subparsers(dest="trace_command", required=True)

    q = ts.add_parser("info", help="channels, counts, duration, metadata, verdicts")
    q.add_argument("file", type=Path)
    q.set_defaults(func=run_info)

    q = ts.add_parser("verify", help="structure, CRCs, counts, schemas, frame counters "
                      "(exit 1 when problems are found)")
    q.add_argument("file", type=Path)
    q.set_defaults(func=run_verify)

    q = ts.add_parser("plot", help="plot signals against time, with scenario events")
    q.add_argument("file", type=Path)
    q.add_argument("signals", nargs="+", metavar="SIGNAL",
                   help="a field of /plant/truth or /drive/telemetry, or TOPIC.FIELD")
    q.add_argument("--out", type=Path, help="PNG file (default: next to the trace)")
    q.set_defaults(func=run_plot)

    q = ts.add_parser("export", help="one topic's messages as CSV")
    q.add_argument("file", type=Path)
    q.add_argument("--topic", required=True)
    q.add_argument("--csv", action="store_true", required=True, help="CSV (the only format)")
    q.add_argument("--out", type=Path, help="CSV file (default: standard output)")
    q.set_defaults(func=run_export)

    q = ts.add_parser("diff", help="compare the signals of two traces (exit 1 outside "
                      "tolerance)")
    q.add_argument("a", type=Path)
    q.add_argument("b", type=Path)
    q.add_argument("--tol", action="append", default=[], metavar="SIGNAL=ABS",
                   help="absolute tolerance of a signal, e.g. --tol force_true_n=1e-3")
    q.set_defaults(func=run_diff)

    q = ts.add_parser("check", help="evaluate the specs again on a stored trace")
    q.add_argument("file", type=Path)
    q.add_argument("specfile", type=Path, nargs="?",
                   help="scenario file, or a file of [[specs]], to judge instead of the "
                   "trace's own specs")
    q.set_defaults(func=run_check)

    q = ts.add_parser("recover", help="copy what a killed run's trace holds into a "
                      "finished MCAP")
    q.add_argument("file", type=Path)
    q.add_argument("--out", type=Path, help="default: FILE with .recovered before .mcap")
    q.set_defaults(func=run_recover)


def _fmt_s(ns: int) -> str:
    return f"{ns / 1e9:.6g} s"


def run_info(args: argparse.Namespace) -> int:
    from hil.trace.info import info_text
    from hil.trace.model import open_trace

    trace = open_trace(args.file, need_finished=False)
    print(info_text(trace))
    if not trace.scan.finished:
        print(f"hil trace info: warning: {args.file} is not finished; `hil trace recover` "
              "makes a finished copy", file=sys.stderr)
    return 0


def run_verify(args: argparse.Namespace) -> int:
    from hil.trace.verify import verify

    rep = verify(args.file)
    for n in rep.notes:
        print(f"note: {n}")
    if rep.ok:
        print(f"{args.file}: OK")
        return 0
    print(f"{args.file}: {len(rep.problems)} problem(s):")
    for p in rep.problems:
        print(f"  - {p}")
    return 1


def run_plot(args: argparse.Namespace) -> int:
    from hil.trace.model import open_trace
    from hil.trace.plot import plot

    out = args.out or args.file.with_suffix(".png")
    plot(open_trace(args.file), args.signals, out)
    print(out)
    return 0


def run_export(args: argparse.Namespace) -> int:
    from hil.trace.export import write_csv
    from hil.trace.model import open_trace

    trace = open_trace(args.file)
    if args.out is None:
        try:
            write_csv(trace, args.topic, sys.stdout)
        except BrokenPipeError:  # `| head`: the reader has what it wanted
            sys.stderr.close()
    else:
        with args.out.open("w", newline="") as f:
            n = write_csv(trace, args.topic, f)
        print(f"{args.out}: {n} rows of {args.topic}", file=sys.stderr)
    return 0


def run_diff(args: argparse.Namespace) -> int:
    from hil.trace.diff import diff, diff_table, parse_tolerances
    from hil.trace.model import open_trace

    tol = parse_tolerances(args.tol)
    rows = diff(open_trace(args.a), open_trace(args.b), tol)
    print(diff_table(rows))
    bad = [r for r in rows if not r.ok]
    if bad:
        print(f"\n{len(bad)} signal(s) outside tolerance: {', '.join(r.signal for r in bad)}")
        return 1
    return 0


def run_check(args: argparse.Namespace) -> int:
    from hil.specs import FAIL, UNSET
    from hil.trace.info import table, value_text
    from hil.trace.model import open_trace
    from hil.trace.rejudge import check

    res = check(open_trace(args.file), args.specfile)
    rows = [["spec", "measured", "limit", "verdict", "in the run"]]
    for m in res.measurements:
        row = res.stored.get(m.name)
        rows.append([m.name, value_text(m.value, m.unit), m.limit or "-", m.outcome,
                     "-" if row is None else str(row.get("outcome"))])
    print(f"scenario {res.scenario.name} ({args.file})")
    print(table(rows))
    if res.differences:
        print("\nverdicts differ from the run's own (/hil/verdicts):")
        for d in res.differences:
            print(f"  - {d}")
        return 1
    if not res.measurements:
        print("no specs to judge")
    return 1 if any(m.outcome in (FAIL, UNSET) for m in res.measurements) else 0


def run_recover(args: argparse.Namespace) -> int:
    from hil.trace.recover import recover

    r = recover(args.file, args.out)
    if r.was_finished:
        print(f"{args.file}: was already finished; copied anyway")
    for p in r.problems:
        print(f"found: {p}")
    if r.rebuilt:
        print(f"rebuilt {r.total} messages from the run's journal and bus spool beside "
              f"{args.file} ({r.source_bytes} bytes, not used) into {r.out}")
    else:
        print(f"recovered {r.total} messages from {r.good_bytes} of {r.source_bytes} bytes "
              f"into {r.out}")
    if r.salvaged_messages:
        print(f"  ({r.salvaged_messages} of them from the chunk the cut runs through, whose "
              "CRC cannot be checked)")
    width = max((len(t) for t in r.messages), default=5)
    for topic, n in sorted(r.messages.items()):
        print(f"  {topic.ljust(width)}  {n:8d}  last at "
              f"{_fmt_s(r.last_log_time_ns[topic] - r.origin_ns)}")
    return 0
