"""Boundary searches: find by HIL runs where a parameter makes the loop unstable.

Each probe is a real HIL run of the probe scenario with the parameter overridden; its
``growth_rate`` spec gives the growth of the oscillation (1/s, < 0 decaying). The search
keeps a bracket [stable, unstable] and narrows it by regula falsi (Illinois) where both
ends have a measured rate, by bisection where the unstable end ran away before its rate
could be fitted. The answer is the zero of the rate, interpolated in the last bracket.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from hil.errors import ScenarioError
from hil.outcome import RunOutcome
from hil.scenario import Scenario, load_scenario

SEARCH_KEYS = {"name", "scenario", "parameter", "lo", "hi", "spec", "probes", "tolerance_pct",
               "doc"}


@dataclass
class SearchDef:
    name: str
    scenario: Path
    parameter: str
    lo: float
    hi: float
    spec: str
    probes: int = 5
    tolerance_pct: float = 2.0
    doc: str = ""

    def probe_scenario(self, value: float) -> Scenario:
        return load_scenario(self.scenario, {self.parameter: value})


@dataclass
class Probe:
    value: float
    growth_per_s: float | None  # None: no rate could be fitted
    verdict: str
    unstable: bool
    out_dir: str
    detail: str = ""


@dataclass
class SearchResult:
    name: str
    parameter: str
    probes: list[Probe] = field(default_factory=list)
    estimate: float | None = None
    bracket: tuple[float, float] | None = None
    predicted: dict[str, Any] = field(default_factory=dict)  # eq13_limit, exact boundary
    gap_pct: float | None = None
    tolerance_pct: float = 2.0
    outcome: str = "UNSET"
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def parse_search(path: Path, key: str, raw: Any) -> SearchDef:
    if not isinstance(raw, dict):
        raise ScenarioError(path, key, "must be a table")
    for k in raw:
        if k not in SEARCH_KEYS:
            raise ScenarioError(path, f"{key}.{k}", f"unknown key (known: "
                                f"{', '.join(sorted(SEARCH_KEYS))})")
    for k in ("name", "scenario", "parameter", "lo", "hi", "spec"):
        if k not in raw:
            raise ScenarioError(path, f"{key}.{k}", "missing value")
    lo, hi = raw["lo"], raw["hi"]
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (lo, hi)) or (
            not lo < hi):
        raise ScenarioError(path, f"{key}.hi", f"lo and hi must be numbers with lo < hi, got "
                            f"{lo!r}, {hi!r}")
    probes = raw.get("probes", 5)
    if not isinstance(probes, int) or probes < 2:
        raise ScenarioError(path, f"{key}.probes", f"must be an integer >= 2, got {probes!r}")
    sd = SearchDef(str(raw["name"]), path.parent / str(raw["scenario"]), str(raw["parameter"]),
                   float(lo), float(hi), str(raw["spec"]), probes,
                   float(raw.get("tolerance_pct", 2.0)), str(raw.get("doc", "")))
    # every probe must be a valid scenario, with the named growth_rate spec
    for v in (sd.lo, sd.hi):
        scn = sd.probe_scenario(v)
        spec = next((s for s in scn.specs if s.name == sd.spec), None)
        if spec is None or spec.kind != "growth_rate":
            raise ScenarioError(sd.scenario, "specs", f"needs a growth_rate spec named "
                                f"{sd.spec!r} for search {sd.name!r}")
    return sd


def predicted_boundary(sd: SearchDef) -> dict[str, Any]:
    """eq. (13) and the exact boundary from the sampled-data model's poles (host side)."""
    if sd.parameter != "firmware.mass_rfob_kg":
        return {}
    from hil.analysis import mass_boundary

    mb = mass_boundary(sd.probe_scenario(sd.lo))
    return {"eq13_limit": mb["eq13_limit"], "exact_sampled": mb["upper_sampled"],
            "exact_continuous": mb["upper_continuous"],
            "exact_continuous_amp": mb["upper_continuous_amp"]}


def run_search(sd: SearchDef, out_dir: Path,
               run: Callable[[Scenario, Path], RunOutcome],
               predicted: dict[str, Any] | None = None,
               progress: Callable[[str], None] | None = None,
               run_two: Callable[[list[tuple[Scenario, Path]]], list[RunOutcome]] | None = None,
               ) -> SearchResult:
    """``run_two``: runs two probes at once (on two buses); the bracket's ends take it."""
    res = SearchResult(sd.name, sd.parameter, predicted=predicted or {},
                       tolerance_pct=sd.tolerance_pct)

    def job(v: float, i: int) -> tuple[Scenario, Path]:
        return sd.probe_scenario(v), out_dir / f"probe_{i:02d}_{v:.6g}"

    def judged(v: float, o: RunOutcome) -> Probe:
        m = next((x for x in o.measurements if x.name == sd.spec), None)
        rate = None if m is None else m.value
        # no fittable rate but a run that went on: it ran away before the window
        unstable = rate > 0 if rate is not None else (o.error is None)
        p = Probe(v, rate, o.verdict, unstable, str(o.out_dir),
                  o.error or ("" if m is None else m.detail))
        res.probes.append(p)
        if progress:
            progress(f"{sd.name}: {sd.parameter} = {v:.6g}: growth "
                     f"{'-' if rate is None else f'{rate:+.3f}'} 1/s "
                     f"({'unstable' if unstable else 'stable'})")
        return p

    def probe(v: float) -> Probe:
        return judged(v, run(*job(v, len(res.probes))))

    if run_two is not None:
        o_lo, o_hi = run_two([job(sd.lo, 0), job(sd.hi, 1)])
        lo, hi = judged(sd.lo, o_lo), judged(sd.hi, o_hi)
    else:
        lo, hi = probe(sd.lo), probe(sd.hi)
    if lo.unstable or not hi.unstable or (lo.growth_per_s is None):
        res.detail = (f"the bracket does not hold: {sd.lo:g} is "
                      f"{'unstable' if lo.unstable else 'stable'}, {sd.hi:g} is "
                      f"{'unstable' if hi.unstable else 'stable'}")
        return res
    side = 0  # Illinois: halve the weight of an end that stays put twice
    wlo, whi = 1.0, 1.0
    for _ in range(sd.probes - 2):
        if hi.growth_per_s is not None and lo.growth_per_s is not None:
            glo, ghi = lo.growth_per_s * wlo, hi.growth_per_s * whi
            x = lo.value + (hi.value - lo.value) * (-glo) / (ghi - glo)
        else:
            x = 0.5 * (lo.value + hi.value)
        p = probe(x)
        if p.unstable:
            hi, whi = p, 1.0
            wlo = wlo / 2 if side == -1 else 1.0
            side = -1
        else:
            lo, wlo = p, 1.0
            whi = whi / 2 if side == 1 else 1.0
            side = 1
    res.bracket = (lo.value, hi.value)
    if lo.growth_per_s is not None and hi.growth_per_s is not None:
        g0, g1 = lo.growth_per_s, hi.growth_per_s
        res.estimate = lo.value + (hi.value - lo.value) * (-g0) / (g1 - g0)
    else:
        res.estimate = 0.5 * (lo.value + hi.value)
    exact = res.predicted.get("exact_sampled")
    if exact:
        res.gap_pct = (res.estimate - exact) / exact * 100
        res.outcome = "PASS" if abs(res.gap_pct) <= sd.tolerance_pct else "FAIL"
        eq13 = res.predicted.get("eq13_limit")
        res.detail = (f"HIL {res.estimate:.5g}, exact (sampled poles) {exact:.5g} "
                      f"({res.gap_pct:+.2f} %)" + (f", eq. (13) {eq13:.5g} "
                                                   f"({(res.estimate - eq13) / eq13 * 100:+.2f} %)"
                                                   if eq13 else ""))
    else:
        res.outcome = "UNSET"  # a boundary with nothing to hold it against judges nothing
        res.detail = f"HIL {res.estimate:.5g} (no model boundary to compare with)"
    return res
