"""Design files (TOML): the ranges the drive must cope with, the fixed and the free
firmware parameters, and the requirement. Checked completely before anything is
computed; a problem is a ScenarioError naming the file, the key and what is wrong.

    [design]
    name = "table2"
    nominal_mass_kg = 0.8      # the mass the drive is told; default: the middle of the range
    objective = "settling"     # minimize the worst-case 2 % settling, or "phase_margin"
    force_cmd_n = 0.2          # the step of the scenario and the sweep written
    horizon_s = 2.0            # step responses are judged over this long
    mc_cases = 1000            # the verifying Monte Carlo (--verify)

    [plant]                    # a number is fixed, [low, high] a range
    mass_kg = [0.6, 1.1]
    virtual_mass_kg = [0.70, 0.94]   # optional: the paper's emulated fluctuation (below)
    kt_n_per_a = 15.0
    amp_bandwidth_hz = 5000.0  # fixed only
    env_stiffness_n_per_m = [200.0, 2500.0]
    env_damping_n_s_per_m = 10.8

    [firmware]                 # protocols/params.toml names: a number fixed, [lo, hi] free
    period_s = 1.0e-4          # fixed only
    force_gain_per_kg = 1.5
    g_dob_rad_per_s = 1500.0
    g_rfob_rad_per_s = 1000.0
    mass_rfob_kg = [0.3, 1.2]
    lead_gain = [1.0, 3.0]     # lead_enabled = 0 designs without the lead

    [requirement]
    phase_margin_deg = 45.0    # minimum over the range, of every loop in `loops`
    loops = ["L1"]             # loop breakings: L1 (eq. 14), L2 (eq. 17), L3 (eq. 19)
    overshoot_pct = 40.0       # maximum over the range
    settling_s = 1.0           # maximum 2 % settling over the range

With ``virtual_mass_kg`` (section 5 of the paper) the true mass stays ``mass_kg`` and the
drive's nominal masses follow the virtual mass Mv: at a point of the range they are
Mn = (value at the nominal mass) x Mv / nominal_mass_kg, as the experiment sets
Mn_dob = Mv and Mn_rfob = 0.85 Mv. The table written is the one at Mv = nominal_mass_kg.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.errors import ScenarioError
from hil.scenario import _num  # the scenario files' number check, the same messages

RANGE_KEYS = ("mass_kg", "virtual_mass_kg", "kt_n_per_a", "env_stiffness_n_per_m",
              "env_damping_n_s_per_m")
PLANT_KEYS = (*RANGE_KEYS, "amp_bandwidth_hz")
# firmware parameter -> ModelParams field; period_s and lead_enabled are handled apart
FIRMWARE_FIELDS = {
    "kt_dob_n_per_a": "kt_dob", "mass_dob_kg": "mass_dob", "kt_rfob_n_per_a": "kt_rfob",
    "mass_rfob_kg": "mass_rfob", "g_dob_rad_per_s": "g_dob", "g_rfob_rad_per_s": "g_rfob",
    "force_gain_per_kg": "cf", "lead_gain": "lead_gain",
    "lead_corner_rad_per_s": "lead_corner",
}
REQUIRED_FIRMWARE = ("period_s", "force_gain_per_kg", "g_dob_rad_per_s", "g_rfob_rad_per_s")
OBJECTIVES = ("settling", "phase_margin")
LOOPS = ("L1", "L2", "L3")
DESIGN_KEYS = {"name", "description", "nominal_mass_kg", "objective", "force_cmd_n",
               "horizon_s", "mc_cases", "seed"}
REQUIREMENT_KEYS = {"phase_margin_deg", "loops", "overshoot_pct", "settling_s"}
# free-parameter bounds when the file names none (multiples of the nominal mass; lead)
DEFAULT_FREE = {"mass_rfob_kg": (0.3, 1.3), "lead_gain": (1.0, 3.0),
                "lead_corner_rad_per_s": (3.0, 300.0)}


@dataclass
class Requirement:
    phase_margin_deg: float | None
    loops: tuple[str, ...]
    overshoot_pct: float | None
    settling_s: float | None


@dataclass
class DesignSpec:
    path: Path
    name: str
    description: str
    nominal_mass_kg: float
    objective: str
    force_cmd_n: float
    horizon_s: float
    mc_cases: int
    seed: int
    ranges: dict[str, tuple[float, float]]   # RANGE_KEYS present; fixed ones as (v, v)
    amp_bandwidth_hz: float
    period_s: float
    fixed: dict[str, float]                  # firmware name -> value
    free: dict[str, tuple[float, float]]     # firmware name -> bounds
    lead: bool
    requirement: Requirement
    source: str = field(repr=False, default="")

    @property
    def virtual(self) -> bool:
        return "virtual_mass_kg" in self.ranges

    @property
    def uncertain(self) -> list[str]:
        """The range keys that vary."""
        return [k for k, (lo, hi) in self.ranges.items() if hi > lo]

    def nominal_point(self) -> dict[str, float]:
        """The middle of every range (the virtual mass at the nominal mass)."""
        out = {k: 0.5 * (lo + hi) for k, (lo, hi) in self.ranges.items()}
        if self.virtual:
            out["virtual_mass_kg"] = self.nominal_mass_kg
        return out


def _value_or_range(path: Path, key: str, v: Any, positive: bool = True
                    ) -> tuple[float, float]:
    if isinstance(v, list):
        if len(v) != 2:
            raise ScenarioError(path, key, f"a range is [low, high], got {v!r}")
        lo = _num(path, f"{key}[0]", v[0], positive=positive)
        hi = _num(path, f"{key}[1]", v[1], positive=positive)
        if not lo < hi:
            raise ScenarioError(path, key, f"low must be below high, got [{lo:g}, {hi:g}]")
        return lo, hi
    x = _num(path, key, v, positive=positive)
    return x, x


def _table(path: Path, key: str, raw: dict[str, Any], allowed: set[str] | tuple[str, ...]
           ) -> dict[str, Any]:
    t = raw.get(key, {})
    if not isinstance(t, dict):
        raise ScenarioError(path, key, f"must be a table [{key}]")
    for k in t:
        if k not in allowed:
            raise ScenarioError(path, f"{key}.{k}",
                                f"unknown key (known: {', '.join(sorted(allowed))})")
    return t


def load_design(path: Path | str) -> DesignSpec:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError(path, "", f"cannot read: {e.strerror}") from e
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(path, "", f"not valid TOML: {e}") from e
    return parse_design(path, raw, text)


def parse_design(path: Path, raw: dict[str, Any], source: str = "") -> DesignSpec:
    from protocols import load_params

    for k in raw:
        if k not in ("design", "plant", "firmware", "requirement"):
            raise ScenarioError(path, k, "unknown table (known: design, plant, firmware, "
                                "requirement)")
    for k in ("design", "plant", "firmware", "requirement"):
        if k not in raw:
            raise ScenarioError(path, k, f"missing table [{k}]")
    d = _table(path, "design", raw, DESIGN_KEYS)
    pl = _table(path, "plant", raw, PLANT_KEYS)
    defs = load_params()
    fw_allowed = set(FIRMWARE_FIELDS) | {"period_s", "lead_enabled"}
    fw = _table(path, "firmware", raw, fw_allowed)
    rq = _table(path, "requirement", raw, REQUIREMENT_KEYS)

    ranges: dict[str, tuple[float, float]] = {}
    for k in RANGE_KEYS:
        if k in pl:
            ranges[k] = _value_or_range(path, f"plant.{k}", pl[k],
                                        positive=k != "env_damping_n_s_per_m")
            if k == "env_damping_n_s_per_m" and ranges[k][0] < 0:
                raise ScenarioError(path, f"plant.{k}", "must be >= 0")
        elif k != "virtual_mass_kg":
            raise ScenarioError(path, f"plant.{k}", "missing value (a number or [low, high])")
    if "amp_bandwidth_hz" not in pl:
        raise ScenarioError(path, "plant.amp_bandwidth_hz", "missing value")
    amp = _num(path, "plant.amp_bandwidth_hz", pl["amp_bandwidth_hz"], positive=True)

    mass_lo, mass_hi = ranges.get("virtual_mass_kg", ranges["mass_kg"])
    nominal = _num(path, "design.nominal_mass_kg", d.get("nominal_mass_kg",
                                                         0.5 * (mass_lo + mass_hi)),
                   positive=True)
    if "virtual_mass_kg" in ranges and not mass_lo <= nominal <= mass_hi:
        raise ScenarioError(path, "design.nominal_mass_kg", f"{nominal:g} kg lies outside "
                            f"plant.virtual_mass_kg [{mass_lo:g}, {mass_hi:g}]")
    objective = d.get("objective", "settling")
    if objective not in OBJECTIVES:
        raise ScenarioError(path, "design.objective",
                            f"must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    name = d.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ScenarioError(path, "design.name", "must be a non-empty string")
    horizon = _num(path, "design.horizon_s", d.get("horizon_s", 2.0), positive=True)
    force = _num(path, "design.force_cmd_n", d.get("force_cmd_n", 0.1), positive=True)
    cases = d.get("mc_cases", 1000)
    if isinstance(cases, bool) or not isinstance(cases, int) or cases < 1:
        raise ScenarioError(path, "design.mc_cases", f"must be a whole number >= 1, got "
                            f"{cases!r}")
    seed = d.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ScenarioError(path, "design.seed", f"must be an integer, got {seed!r}")

    for k in REQUIRED_FIRMWARE:
        if k not in fw:
            raise ScenarioError(path, f"firmware.{k}", "missing value")
    if isinstance(fw["period_s"], list):
        raise ScenarioError(path, "firmware.period_s", "must be a number (Ts is not designed)")
    lead_flag = fw.get("lead_enabled", 1)
    if lead_flag not in (0, 1) or isinstance(lead_flag, bool):
        raise ScenarioError(path, "firmware.lead_enabled", f"must be 0 or 1, got {lead_flag!r}")
    lead = bool(lead_flag)
    kt_mid = 0.5 * sum(ranges["kt_n_per_a"])
    given = dict(fw)
    given.setdefault("kt_dob_n_per_a", kt_mid)
    given.setdefault("kt_rfob_n_per_a", kt_mid)
    given.setdefault("mass_dob_kg", nominal)
    given.setdefault("mass_rfob_kg", [DEFAULT_FREE["mass_rfob_kg"][0] * nominal,
                                      DEFAULT_FREE["mass_rfob_kg"][1] * nominal])
    if lead:
        for k in ("lead_gain", "lead_corner_rad_per_s"):
            given.setdefault(k, list(DEFAULT_FREE[k]))
    else:
        for k in ("lead_gain", "lead_corner_rad_per_s"):
            if k in fw:
                raise ScenarioError(path, f"firmware.{k}", "given with lead_enabled = 0")
    fixed: dict[str, float] = {}
    free: dict[str, tuple[float, float]] = {}
    for k, v in given.items():
        if k == "lead_enabled":
            continue
        key = f"firmware.{k}"
        lo, hi = _value_or_range(path, key, v, positive=k not in ("mass_rfob_kg",))
        for x in (lo, hi):
            problem = defs[k].check(x)
            if problem:
                raise ScenarioError(path, key, problem)
        if lo == hi and not isinstance(v, list):
            fixed[k] = lo
        else:
            free[k] = (lo, hi)
    period = fixed["period_s"]
    for g in ("g_dob_rad_per_s", "g_rfob_rad_per_s", "lead_corner_rad_per_s"):
        if g not in fixed and g not in free:
            continue
        lo_lim, hi_lim = (1e-4, 1.0) if g.startswith("lead") else (0.01, 1.0)
        lo, hi = free.get(g, (fixed.get(g, 0.0), fixed.get(g, 0.0)))
        if not (lo_lim <= lo * period and hi * period < hi_lim):
            raise ScenarioError(path, f"firmware.{g}", f"times period_s must lie in "
                                f"[{lo_lim:g}, {hi_lim:g}) (the drive's limit), got "
                                f"[{lo * period:g}, {hi * period:g}]")

    loops = rq.get("loops", ["L1"])
    if not isinstance(loops, list) or not loops or any(x not in LOOPS for x in loops):
        raise ScenarioError(path, "requirement.loops", f"must be a non-empty list of "
                            f"{', '.join(LOOPS)}, got {loops!r}")
    req = Requirement(
        phase_margin_deg=None if "phase_margin_deg" not in rq else _num(
            path, "requirement.phase_margin_deg", rq["phase_margin_deg"]),
        loops=tuple(loops),
        overshoot_pct=None if "overshoot_pct" not in rq else _num(
            path, "requirement.overshoot_pct", rq["overshoot_pct"]),
        settling_s=None if "settling_s" not in rq else _num(
            path, "requirement.settling_s", rq["settling_s"], positive=True))
    if req.phase_margin_deg is not None and not 0 < req.phase_margin_deg < 90:
        raise ScenarioError(path, "requirement.phase_margin_deg",
                            f"must lie in (0, 90) degrees, got {req.phase_margin_deg:g}")
    if req.overshoot_pct is not None and req.overshoot_pct < 0:
        raise ScenarioError(path, "requirement.overshoot_pct", "must be >= 0")
    if req.settling_s is not None and req.settling_s >= horizon:
        raise ScenarioError(path, "requirement.settling_s", f"{req.settling_s:g} s must be "
                            f"shorter than design.horizon_s ({horizon:g} s)")
    if not free:
        raise ScenarioError(path, "firmware", "nothing to design: no parameter is given as "
                            "a range [low, high]")
    return DesignSpec(path=path, name=name, description=str(d.get("description", "")),
                      nominal_mass_kg=nominal, objective=objective, force_cmd_n=force,
                      horizon_s=horizon, mc_cases=cases, seed=seed, ranges=ranges,
                      amp_bandwidth_hz=amp, period_s=period, fixed=fixed, free=free,
                      lead=lead, requirement=req, source=source)
