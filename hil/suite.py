"""Suites: a set of scenarios plus checks across them (suite.toml)."""

from __future__ import annotations

import itertools
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil import paths
from hil.errors import ScenarioError
from hil.outcome import RunOutcome
from hil.scenario import Scenario, load_scenario
from hil.search import SearchDef, SearchResult, parse_search

SCENARIO_DIR = paths.scenarios_dir()
CHECK_KINDS = ("decreasing", "increasing")


@dataclass
class SuiteCheck:
    name: str
    kind: str
    spec: str
    scenarios: list[str]
    doc: str = ""
    informational: bool = False  # a claim to report (HOLDS / DOES NOT HOLD), not to fail on


@dataclass
class Suite:
    path: Path
    name: str
    description: str
    scenarios: list[Scenario]
    checks: list[SuiteCheck] = field(default_factory=list)
    searches: list[SearchDef] = field(default_factory=list)


@dataclass
class CheckResult:
    name: str
    kind: str
    spec: str
    values: list[tuple[str, float | None]]
    outcome: str  # PASS, FAIL, UNSET; for informational checks HOLDS or DOES NOT HOLD
    detail: str
    informational: bool = False
    doc: str = ""

    @property
    def fails_suite(self) -> bool:
        return not self.informational and self.outcome != "PASS"


def find_suites(name_or_path: str) -> list[Path]:
    """A suite.toml, a folder holding suite.toml files, or a folder name under scenarios/."""
    p = Path(name_or_path)
    for cand in (p, SCENARIO_DIR / name_or_path):
        if cand.is_file():
            return [cand]
        if cand.is_dir():
            found = sorted(cand.rglob("suite.toml"))
            if found:
                return found
    known = sorted(d.name for d in SCENARIO_DIR.iterdir() if d.is_dir()) if (
        SCENARIO_DIR.is_dir()) else []
    raise ScenarioError(name_or_path, "", "no suite.toml there and no such suite "
                        f"(known suites: {', '.join(known) or 'none'})")


def load_suite(path: Path) -> Suite:
    try:
        raw = tomllib.loads(path.read_text())
    except OSError as e:
        raise ScenarioError(path, "", f"cannot read: {e.strerror}") from e
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(path, "", f"not valid TOML: {e}") from e
    for k in raw:
        if k not in ("suite", "checks", "searches"):
            raise ScenarioError(path, k, "unknown key (known: checks, searches, suite)")
    s: dict[str, Any] = raw.get("suite", {})
    for k in s:
        if k not in ("name", "description", "scenarios"):
            raise ScenarioError(path, f"suite.{k}", "unknown key (known: description, name, "
                                "scenarios)")
    files = s.get("scenarios", [])
    searches = [parse_search(path, f"searches[{i}]", x)
                for i, x in enumerate(raw.get("searches", []))]
    if not isinstance(files, list) or not (files or searches):
        raise ScenarioError(path, "suite.scenarios", "missing list of scenario files")
    scenarios = [load_scenario(path.parent / f) for f in files]
    names = [sc.name for sc in scenarios]
    if len(set(names)) != len(names):
        raise ScenarioError(path, "suite.scenarios", "scenario names must be unique")
    checks = []
    for i, c in enumerate(raw.get("checks", [])):
        key = f"checks[{i}]"
        for k in c:
            if k not in ("name", "kind", "spec", "scenarios", "doc", "informational"):
                raise ScenarioError(path, f"{key}.{k}", "unknown key")
        for k in ("name", "kind", "spec", "scenarios"):
            if k not in c:
                raise ScenarioError(path, f"{key}.{k}", "missing value")
        if c["kind"] not in CHECK_KINDS:
            raise ScenarioError(path, f"{key}.kind", f"must be one of {', '.join(CHECK_KINDS)}")
        for sn in c["scenarios"]:
            sc = next((x for x in scenarios if x.name == sn), None)
            if sc is None:
                raise ScenarioError(path, f"{key}.scenarios", f"no scenario named {sn!r}")
            if c["spec"] not in {sp.name for sp in sc.specs}:
                raise ScenarioError(path, f"{key}.spec",
                                    f"scenario {sn!r} has no spec named {c['spec']!r}")
        if not isinstance(c.get("informational", False), bool):
            raise ScenarioError(path, f"{key}.informational", "must be true or false")
        checks.append(SuiteCheck(c["name"], c["kind"], c["spec"], list(c["scenarios"]),
                                 str(c.get("doc", "")), bool(c.get("informational", False))))
    return Suite(path, str(s.get("name", path.parent.name)), str(s.get("description", "")),
                 scenarios, checks, searches)


def evaluate_checks(suite: Suite, outcomes: dict[str, RunOutcome]) -> list[CheckResult]:
    results = []
    for c in suite.checks:
        vals: list[tuple[str, float | None]] = []
        for sn in c.scenarios:
            o = outcomes.get(sn)
            m = None if o is None else next((x for x in o.measurements if x.name == c.spec), None)
            vals.append((sn, None if m is None else m.value))
        nums = [v for _, v in vals if v is not None]
        if len(nums) != len(vals):
            outcome, detail = "UNSET", "a value is missing"
        else:
            sign = -1.0 if c.kind == "decreasing" else 1.0
            ok = all(sign * (b - a) > 0 for a, b in itertools.pairwise(nums))
            if c.informational:
                outcome = "HOLDS" if ok else "DOES NOT HOLD"
            else:
                outcome = "PASS" if ok else "FAIL"
            op = " > " if c.kind == "decreasing" else " < "
            detail = op.join(f"{v:.4g}" for v in nums)
        results.append(CheckResult(c.name, c.kind, c.spec, vals, outcome, detail,
                                   c.informational, c.doc))
    return results


def write_suite_summary(path: Path, suite: Suite, outcomes: dict[str, RunOutcome],
                        checks: list[CheckResult], verdict: str,
                        searches: list[SearchResult] | None = None) -> None:
    data = {
        "suite": suite.name,
        "verdict": verdict,
        "runs": {n: {"verdict": o.verdict, "error": o.error, "out_dir": str(o.out_dir),
                     "measurements": [m.to_dict() for m in o.measurements]}
                 for n, o in outcomes.items()},
        "checks": [vars(c) for c in checks],
        "searches": [r.to_dict() for r in searches or []],
    }
    path.write_text(json.dumps(data, indent=2, default=str) + "\n")
