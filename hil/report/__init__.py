"""Reports of runs and suites: terminal tables, JUnit XML, an HTML report with figures.

Importing this package stays cheap (the terminal tables run inside the test VM); the
JUnit, figure and HTML code, with matplotlib and python-control, is imported on use.
"""

from __future__ import annotations

from pathlib import Path

from hil.report.tables import checks_table, verdict_table


def write_suite_report(suite_dir: Path) -> dict[str, Path]:
    """junit.xml, report.html and its PNG figures for a suite folder holding suite.json.

    Returns {"junit": ..., "html": ..., "<figure name>": ...}. Reads only what the runs
    left behind (suite.json, each run's summary.json, trace.mcap, prediction.json).
    """
    from hil.report.html import write_suite_report as _write

    return _write(Path(suite_dir))


__all__ = ["checks_table", "verdict_table", "write_suite_report"]
