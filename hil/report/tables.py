"""Verdict tables for the terminal."""

from __future__ import annotations

from hil.run import RunOutcome
from hil.suite import CheckResult


def _table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    out = []
    for j, r in enumerate(rows):
        out.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        if j == 0:
            out.append("  ".join("-" * w for w in widths))
    return "\n".join(out)


def _value(v: float | None, unit: str) -> str:
    return "-" if v is None else f"{v:.6g} {unit}".rstrip()


def verdict_table(outcomes: list[RunOutcome]) -> str:
    rows = [["scenario", "spec", "measured", "limit", "verdict"]]
    for o in outcomes:
        if o.error:
            rows.append([o.scenario, "(rig)", "-", "-", f"ERROR: {o.error}"])
        for m in o.measurements:
            rows.append([o.scenario, m.name, _value(m.value, m.unit), m.limit or "-",
                         m.outcome])
    return _table(rows)


def checks_table(checks: list[CheckResult]) -> str:
    rows = [["suite check", "spec", "values", "verdict"]]
    for c in checks:
        rows.append([c.name, c.spec, c.detail, c.outcome])
    return _table(rows)
