"""`hil suite NAME|PATH --out DIR`: run every scenario of one or more suites."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hil.cli.common import add_bus_args, ensure_vcan


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("suite", help="run a suite (a folder under scenarios/, or a suite.toml)")
    p.add_argument("suite", help="suite name (e.g. paper) or path")
    p.add_argument("--out", type=Path, default=Path("runs"), help="output folder (default runs)")
    add_bus_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil import predictions
    from hil.report import checks_table, verdict_table
    from hil.run import run_scenario
    from hil.suite import evaluate_checks, find_suites, load_suite, write_suite_summary

    suites = [load_suite(p) for p in find_suites(args.suite)]  # all checked before any run
    for suite in suites:  # on the host: python-control is slow in the VM
        for scn in suite.scenarios:
            predictions.prepare(scn, args.out / suite.name / scn.name)
    ensure_vcan(args, [args.out])
    worst = 0
    for suite in suites:
        out = args.out / suite.name
        outcomes = {}
        n = len(suite.scenarios)
        for i, scn in enumerate(suite.scenarios, 1):
            print(f"[{i}/{n}] {suite.name}/{scn.name} ...", end=" ", flush=True)
            o = run_scenario(scn, out / scn.name, channel=args.channel)
            outcomes[scn.name] = o
            m = o.summary["metrics"]
            rate = m.get("ticks_per_s")
            print(f"{o.verdict} ({m['ticks']} ticks, "
                  f"{'-' if rate is None else f'{rate:.0f}'} ticks/s)", flush=True)
            if o.summary.get("interrupted"):
                print("interrupted", file=sys.stderr)
                return 130
        checks = evaluate_checks(suite, outcomes)
        verdicts = [o.exit_code for o in outcomes.values()]
        verdicts += [1 if c.fails_suite else 0 for c in checks]
        code = max(verdicts)
        verdict = {0: "PASS", 1: "FAIL"}.get(code, "ERROR")
        write_suite_summary(out / "suite.json", suite, outcomes, checks, verdict)
        print(f"\nsuite {suite.name}: {verdict}\n")
        print(verdict_table(list(outcomes.values())))
        if checks:
            print()
            print(checks_table(checks))
        print(f"\ntraces: {out}/<scenario>/trace.mcap\nsummary: {out / 'suite.json'}\n")
        worst = max(worst, code)
    return worst
