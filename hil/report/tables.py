"""Verdict tables for the terminal."""

from __future__ import annotations

from hil.outcome import RunOutcome
from hil.suite import CheckResult
from hil.textfmt import table, value_text


def verdict_table(outcomes: list[RunOutcome]) -> str:
    rows = [["scenario", "spec", "measured", "limit", "verdict"]]
    for o in outcomes:
        if o.error:
            rows.append([o.scenario, "(rig)", "-", "-", f"ERROR: {o.error}"])
        for m in o.measurements:
            rows.append([o.scenario, m.name, value_text(m.value, m.unit), m.limit or "-",
                         m.outcome])
    return table(rows)


def checks_table(checks: list[CheckResult]) -> str:
    rows = [["suite check", "spec", "values", "verdict"]]
    for c in checks:
        rows.append([c.name, c.spec, c.detail, c.outcome])
    return table(rows)
