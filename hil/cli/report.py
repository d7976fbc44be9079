"""`hil report SUITE_DIR`: junit.xml and report.html (with figures) for a suite's output."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("report", help="write junit.xml and report.html for a suite's output "
                       "folder (the one holding suite.json)")
    p.add_argument("suite_dir", type=Path, help="suite output folder, e.g. runs/paper/table1")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.report import write_suite_report

    files = write_suite_report(args.suite_dir)
    for name, path in files.items():
        print(f"{name}: {path}")
    return 0
