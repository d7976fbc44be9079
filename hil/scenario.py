"""Scenario files (TOML): plant, firmware parameters, a timeline of events and specs.

Everything is checked before anything starts; the first problem found is raised as a
ScenarioError naming the file, the key (dotted, with list indexes) and what is wrong.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import shutil
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import protocols
from hil import paths
from hil.errors import ScenarioError
from hil.signals import SIGNALS
from hil.specs import SPEC_COMMON, SPEC_KINDS, SpecDef
from plant_emulator.faults import FaultSpec
from plant_emulator.physics import PlantParams
from plant_emulator.timeline import Timeline, TimelineEvent
from protocols import NODE_ID_MAX, NODE_ID_MIN, fault_codes, load_params

# event kind -> (the key holding its value or None, other required keys)
EVENT_KINDS: dict[str, tuple[str | None, tuple[str, ...]]] = {
    "enable": (None, ()),
    "disable": (None, ()),
    "clear_fault": (None, ()),
    "force": ("force_cmd_n", ()),
    "force_ramp": ("force_cmd_n", ("duration_s",)),
    "force_sine": ("force_cmd_n", ("amplitude_n", "frequency_hz", "duration_s")),
    "force_chirp": ("force_cmd_n", ("amplitude_n", "f0_hz", "f1_hz", "duration_s")),
    "mass": ("mass_kg", ()),
    "mass_ramp": ("mass_kg", ("duration_s",)),
    "stiffness": ("stiffness_n_per_m", ()),
    "end": (None, ()),  # ends the run early, e.g. `when = "pos_m < 0"` for a runaway probe
    # bus faults (plant_emulator.faults): a window of duration_s; keys of FAULT_KEYS too
    "drop": (None, ("duration_s",)),
    "delay": (None, ("duration_s", "delay_ticks")),
    "duplicate": (None, ("duration_s",)),
    "reorder": (None, ("duration_s",)),
    "corrupt": (None, ("duration_s",)),
    "bus_silence": (None, ("duration_s",)),
    "babble": (None, ("duration_s", "per_tick")),
}
_PICK = {"rate", "seed"}  # a seeded fraction of the message's frames
# fault kind -> (required keys that are not plain numbers, optional keys)
FAULT_KEYS: dict[str, tuple[set[str], set[str]]] = {
    "drop": ({"message"}, _PICK),
    "delay": ({"message"}, _PICK),
    "duplicate": ({"message"}, _PICK),
    "reorder": ({"message"}, _PICK),
    "corrupt": ({"message", "corruption"}, _PICK | {"n_bits"}),
    "bus_silence": (set(), set()),
    "babble": (set(), {"can_id", "starve"}),
}



@dataclass
class Event:
    kind: str
    value: float = 0.0
    at_s: float | None = None
    when: str | None = None  # "contact" or "<signal> <op> <number>", see plant_emulator.timeline
    delay_s: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)  # duration_s, amplitude_n, ...
    fault: dict[str, Any] = field(default_factory=dict)  # message, corruption, rate, ...

    @property
    def label(self) -> str:
        key = EVENT_KINDS[self.kind][0]
        text = self.kind if key is None else f"{self.kind} {key}={self.value:g}"
        if "message" in self.fault:
            text += f" {self.fault['message']}"
        text += "".join(f" {k}={v:g}" for k, v in self.extra.items())
        text += "".join(f" {k}={v}" for k, v in self.fault.items() if k != "message")
        if self.when is not None:
            text += f" when {self.when}" + (f" + {self.delay_s:g} s" if self.delay_s else "")
        return text


@dataclass
class Scenario:
    path: Path
    name: str
    description: str
    duration_s: float
    node_id: int
    plant: PlantParams
    firmware: dict[str, float]
    events: list[Event]
    specs: list[SpecDef]
    source: bytes = field(repr=False, default=b"")
    overrides: dict[str, Any] = field(default_factory=dict)  # `--set` on top of the file
    notes: list[str] = field(default_factory=list)  # what the user should know: defaults used
    # the drive power-cycled before the run: through a labgrid place's power switch
    # (hil suite --place); a spawned drive starts anew for every run anyway
    power_cycle: bool = False
    # its [rig] table, checked (hil.rig.parse_rig_table): under the command line and --rig
    rig: dict[str, Any] = field(default_factory=dict)
    bitrate_bps: float | None = None  # scenario.bitrate_bps: the real bus it is meant for

    @property
    def period_s(self) -> float:
        return self.firmware["period_s"]

    @property
    def n_ticks(self) -> int:
        return round(self.duration_s / self.period_s)

    def tick_of(self, t_s: float) -> int:
        """First tick at or after ``t_s``."""
        return math.ceil(t_s / self.period_s - 1e-9)

    def final_force_cmd_n(self) -> float:
        """The force command in force at the end (profiles end on their target/offset)."""
        f = 0.0
        timed = [e for e in self.events if e.at_s is not None]
        for e in sorted(timed, key=lambda e: e.at_s or 0.0):
            if e.kind.startswith("force"):
                f = e.value
        return f

    def ideal_force_n(self) -> float:
        """The analytic steady state F_res = (Kt / Ktn_rfob) F_cmd (paper, eq. 5 at s = 0)."""
        return self.plant.kt_n_per_a / self.firmware["kt_rfob_n_per_a"] * self.final_force_cmd_n()

    def plant_params(self) -> PlantParams:
        return dataclasses.replace(self.plant)

    def timeline(self) -> Timeline:
        """The events in ticks, as the tick loops (lockstep, wall clock, SIL) play them."""
        def ticks(s: float) -> int:
            return round(s / self.period_s)
        evs = []
        for e in self.events:
            x = e.extra
            evs.append(TimelineEvent(
                kind=e.kind, value=e.value,
                at_tick=None if e.at_s is None else self.tick_of(e.at_s), when=e.when,
                delay_ticks=ticks(e.delay_s), duration_ticks=ticks(x.get("duration_s", 0.0)),
                amplitude=x.get("amplitude_n", 0.0),
                f0_hz=x.get("frequency_hz", x.get("f0_hz", 0.0)), f1_hz=x.get("f1_hz", 0.0),
                label=e.label, fault=_fault_spec(e) if e.kind in FAULT_KEYS else None))
        return Timeline(evs, self.period_s)


def _fault_spec(e: Event) -> FaultSpec:
    """The settings of a bus fault event (its window's ticks are set when it fires)."""
    x = e.extra
    return FaultSpec(kind=e.kind, start_tick=0, end_tick=0,
                     delay_ticks=int(x.get("delay_ticks", 0)), per_tick=int(x.get("per_tick", 1)),
                     **e.fault)


def _num(path: Path, key: str, v: Any, *, positive: bool = False,
         nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(path, key, f"must be a number, got {type(v).__name__} {v!r}")
    if not math.isfinite(v):
        raise ScenarioError(path, key, f"must be finite, got {v!r}")
    if positive and v <= 0:
        raise ScenarioError(path, key, f"must be > 0, got {v!r}")
    if nonneg and v < 0:
        raise ScenarioError(path, key, f"must be >= 0, got {v!r}")
    return float(v)


def _table(path: Path, key: str, v: Any) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise ScenarioError(path, key, f"must be a table, got {type(v).__name__}")
    return v


def _unknown(path: Path, prefix: str, d: dict[str, Any], allowed: set[str]) -> None:
    for k in d:
        if k not in allowed:
            hint = ", ".join(sorted(allowed))
            raise ScenarioError(path, f"{prefix}{k}", f"unknown key (known: {hint})")


def load_scenario(path: Path | str, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load and check a scenario file; ``overrides`` maps dotted keys to new values."""
    path = paths.resolve_scenario(path)  # a shipped scenario by its name, too
    try:
        source = path.read_bytes()
    except OSError as e:
        raise ScenarioError(path, "", f"cannot read: {e.strerror}") from e
    raw = _read_toml(path, source)
    base = raw.get("scenario", {}).get("base") if isinstance(raw.get("scenario"), dict) else None
    if base is not None:
        if not isinstance(base, str):
            raise ScenarioError(path, "scenario.base", "must be a file name (string)")
        bpath = path.parent / base
        try:
            bsource = bpath.read_bytes()
        except OSError as e:
            raise ScenarioError(path, "scenario.base", f"cannot read {bpath}: {e.strerror}") from e
        braw = _read_toml(bpath, bsource)
        if "base" in braw.get("scenario", {}):
            raise ScenarioError(bpath, "scenario.base", "a base file cannot have a base")
        raw = _merge(braw, raw)
        del raw["scenario"]["base"]
        source = bsource + b"\n# ---- " + path.name.encode() + b" ----\n" + source
    apply_overrides(raw, overrides or {})
    return parse_scenario(path, raw, source)


def apply_overrides(raw: dict[str, Any], overrides: dict[str, Any]) -> None:
    """Set dotted keys (``plant.mass_kg``) in a scenario's table, in place."""
    for dotted, value in overrides.items():
        *parents, leaf = dotted.split(".")
        d = raw
        for p in parents:
            d = d.setdefault(p, {})
        d[leaf] = value


def scenario_table_from_source(path: Path | str, source: bytes,
                               name: str | None = None) -> dict[str, Any]:
    """The merged table of a scenario from its stored ``Scenario.source`` (as attached to a
    trace): the file's text, or for a child the base's text, the separator line that
    load_scenario writes, and the child's text. Nothing is read from disk. ``path`` names
    the source in error messages; ``name`` is the file name (default: the path's)."""
    path = Path(path)
    sep = b"\n# ---- " + (name or path.name).encode() + b" ----\n"
    base, found, child = source.rpartition(sep)
    if not found:
        return _read_toml(path, source)
    craw = _read_toml(path, child)
    bname = craw.get("scenario", {}).get("base", "base")
    raw = _merge(_read_toml(path.parent / str(bname), base), craw)
    raw.get("scenario", {}).pop("base", None)
    return raw


_TOML_CACHE: dict[bytes, dict[str, Any]] = {}


def _read_toml(path: Path, source: bytes) -> dict[str, Any]:
    # a sweep loads the same file once per case: parsing cost more than a SIL run's
    # specs; keyed by content, so an edited file is parsed again; a copy, as callers merge
    hit = _TOML_CACHE.get(source)
    if hit is not None:
        return copy.deepcopy(hit)
    try:
        raw = tomllib.loads(source.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ScenarioError(path, "", f"not valid TOML: {e}") from e
    if len(_TOML_CACHE) >= 64:
        _TOML_CACHE.clear()
    _TOML_CACHE[source] = copy.deepcopy(raw)
    return raw


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Tables merge key by key; arrays (events, specs) in ``over`` replace the base's."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _check_bitrate(path: Path, bitrate: float, firmware: dict[str, float],
                   key: str = "scenario.bitrate_bps", whose: str = "") -> None:
    """A real bus caps lockstep: every tick needs SENSOR and ACTUATION, and the drive's two
    telemetry frames every telemetry_decimation ticks, on the wire within Ts. ``whose``
    says where the bitrate came from when not from the scenario (a bus's kernel)."""
    period = firmware["period_s"]
    frames = 2 + 2 / firmware["telemetry_decimation"]
    need = frames * protocols.CLASSIC_FRAME_MAX_BITS / period
    if need > bitrate:
        fit = bitrate / (frames * protocols.CLASSIC_FRAME_MAX_BITS)
        raise ScenarioError(path, key, (
            f"{bitrate:g} bit/s{whose} does not carry {frames:g} frames per tick of "
            f"{period * 1e6:g} us ({need:.0f} bit/s at {protocols.CLASSIC_FRAME_MAX_BITS} "
            f"bits a frame, worst case): at most {fit:.0f} ticks/s fit; lengthen "
            "firmware.period_s or raise firmware.telemetry_decimation"))


MAX_DURATION_ENV = "FORCEHIL_MAX_DURATION_S"
# 6 M ticks at 10 kHz: a lockstep run's per-tick record (TickRecord) fits in memory; a SIL
# run keeps its columns on disk (hil.columns) and takes a bounded memory at any duration
MAX_DURATION_S = 600.0
# a trace's size per tick, measured on the paper suites' traces (250-290 B)
TRACE_BYTES_PER_TICK = 300
# a SIL run's per-tick columns in its run folder while it runs (hil.columns; 201 B a
# tick measured at telemetry_decimation 1), removed when it is done
COLUMN_BYTES_PER_TICK = 210


def max_duration_s() -> float:
    """The longest run accepted: MAX_DURATION_S, or what $FORCEHIL_MAX_DURATION_S says."""
    raw = os.environ.get(MAX_DURATION_ENV)
    if raw is None:
        return MAX_DURATION_S
    try:
        v = float(raw)
    except ValueError:
        v = -1.0
    if not v > 0:
        raise ScenarioError(MAX_DURATION_ENV, "", f"must be a positive number of seconds, "
                            f"got {raw!r}")
    return v


def check_disk(scenarios: list[Scenario], out_dir: Path, columns: bool = False) -> None:
    """Refuse up front runs whose traces would not fit the free disk at ``out_dir``;
    ``columns``: SIL runs, one at a time, each with its columns there too."""
    need = sum(s.n_ticks for s in scenarios) * TRACE_BYTES_PER_TICK
    if columns and scenarios:
        need += max(s.n_ticks for s in scenarios) * COLUMN_BYTES_PER_TICK
    d = out_dir
    while not d.exists() and d != d.parent:
        d = d.parent
    free = shutil.disk_usage(d).free
    if need > free:
        biggest = max(scenarios, key=lambda s: s.n_ticks)
        raise ScenarioError(biggest.path, "scenario.duration_s",
                            f"the traces would take about {need / 1e9:.3g} GB "
                            f"({TRACE_BYTES_PER_TICK} B a tick"
                            + (f", {COLUMN_BYTES_PER_TICK} B more while a SIL run lasts"
                               if columns else "") + f"), {free / 1e9:.3g} GB are "
                            f"free at {out_dir}")


def parse_scenario(path: Path, raw: dict[str, Any], source: bytes = b"") -> Scenario:
    # [sweep] belongs to `hil sweep` (hil/sweep.py); a single run ignores it
    _unknown(path, "", raw, {"scenario", "plant", "firmware", "events", "specs", "sweep",
                             "rig"})
    if "scenario" not in raw:
        raise ScenarioError(path, "scenario", "missing table [scenario]")
    sc = _table(path, "scenario", raw["scenario"])
    _unknown(path, "scenario.", sc, {"name", "description", "duration_s", "node_id", "base",
                                     "bitrate_bps", "power_cycle"})
    if "duration_s" not in sc:
        raise ScenarioError(path, "scenario.duration_s", "missing value")
    duration = _num(path, "scenario.duration_s", sc["duration_s"], positive=True)
    limit = max_duration_s()
    if duration > limit:
        raise ScenarioError(path, "scenario.duration_s", f"{duration:g} s is longer than the "
                            f"{limit:g} s a run may last here (a lockstep run keeps its "
                            f"ticks in memory); raise the bound with {MAX_DURATION_ENV}=SECONDS")
    name = sc.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise ScenarioError(path, "scenario.name", "must be a non-empty string")
    rig: dict[str, Any] = {}
    if "rig" in raw:  # the bus and drive this scenario was written for (hil.rig)
        from hil.rig import parse_rig_table
        rig = parse_rig_table(path, raw["rig"])
        if "node_id" in rig and "node_id" in sc and rig["node_id"] != sc["node_id"]:
            raise ScenarioError(path, "rig.node_id", f"{rig['node_id']} differs from "
                                f"scenario.node_id = {sc['node_id']!r}: give one of them")
    node_id = sc.get("node_id", rig.get("node_id", 1))
    if isinstance(node_id, bool) or not isinstance(node_id, int) or not (
            NODE_ID_MIN <= node_id <= NODE_ID_MAX):
        raise ScenarioError(path, "scenario.node_id", f"must be an integer in "
                            f"[{NODE_ID_MIN}, {NODE_ID_MAX}], got {node_id!r}")

    power_cycle = sc.get("power_cycle", False)
    if not isinstance(power_cycle, bool):
        raise ScenarioError(path, "scenario.power_cycle", f"must be true or false, got "
                            f"{power_cycle!r}")

    # plant
    pl = _table(path, "plant", raw.get("plant", {}))
    fields = {f.name for f in dataclasses.fields(PlantParams)}
    _unknown(path, "plant.", pl, fields)
    for k, v in pl.items():
        _num(path, f"plant.{k}", v)
    plant = PlantParams(**{k: float(v) for k, v in pl.items()})
    for key, problem in plant.validate():
        raise ScenarioError(path, f"plant.{key}", problem)
    notes: list[str] = []
    if "plant" not in raw:  # the plant is what is tested: say what it was
        notes.append("no [plant] table: the plant's defaults were used (" + ", ".join(
            f"{k} = {v:g}" for k, v in dataclasses.asdict(plant).items()) + ")")

    # firmware parameters, checked against the drive's own table
    defs = load_params()
    fw = _table(path, "firmware", raw.get("firmware", {}))
    _unknown(path, "firmware.", fw, set(defs))
    firmware = {n: d.default for n, d in defs.items()}
    for k, v in fw.items():
        problem = defs[k].check(v)
        if problem:
            raise ScenarioError(path, f"firmware.{k}", problem)
        firmware[k] = float(v)
    period = firmware["period_s"]
    # the drive's own limits for single-precision filters (firmware_c/README.md)
    limits = [("g_dob_rad_per_s", 0.01, 1.0), ("g_rfob_rad_per_s", 0.01, 1.0)]
    if firmware["lead_enabled"]:
        limits.append(("lead_corner_rad_per_s", 1e-4, 1.0))
    for g, lo, hi in limits:
        if not lo <= firmware[g] * period < hi:
            how = "high" if firmware[g] * period >= hi else "low"
            raise ScenarioError(path, f"firmware.{g}",
                                f"{firmware[g]:g} rad/s is too {how} for period_s {period:g} "
                                f"(it times period_s must lie in [{lo:g}, {hi:g}))")
    bitrate_bps = None
    if "bitrate_bps" in sc:
        bitrate_bps = _num(path, "scenario.bitrate_bps", sc["bitrate_bps"], positive=True)
        _check_bitrate(path, bitrate_bps, firmware)
    if duration / period < 10:
        raise ScenarioError(path, "scenario.duration_s",
                            f"{duration:g} s is fewer than 10 ticks of {period:g} s")

    # events
    evs = raw.get("events", [])
    if not isinstance(evs, list):
        raise ScenarioError(path, "events", "must be an array of tables [[events]]")
    events = [_parse_event(path, f"events[{i}]", e, duration) for i, e in enumerate(evs)]

    # specs
    sps = raw.get("specs", [])
    if not isinstance(sps, list):
        raise ScenarioError(path, "specs", "must be an array of tables [[specs]]")
    specs: list[SpecDef] = []
    names: set[str] = set()
    for i, s in enumerate(sps):
        key = f"specs[{i}]"
        s = _table(path, key, s)
        kind = s.get("kind")
        if kind not in SPEC_KINDS:
            raise ScenarioError(path, f"{key}.kind",
                                f"must be one of {', '.join(SPEC_KINDS)}, got {kind!r}")
        required, optional = SPEC_KINDS[kind].required, SPEC_KINDS[kind].optional
        _unknown(path, f"{key}.", s, required | optional | SPEC_COMMON)
        for r in sorted(required | {"name"}):
            if r not in s:
                raise ScenarioError(path, f"{key}.{r}", "missing value")
        sname = s["name"]
        if not isinstance(sname, str) or not sname:
            raise ScenarioError(path, f"{key}.name", "must be a non-empty string")
        if sname in names:
            raise ScenarioError(path, f"{key}.name", f"duplicate spec name {sname!r}")
        names.add(sname)
        sig = s.get("signal", SPEC_KINDS[kind].default_signal)
        for k in ("signal", "truth", "input"):
            if k in s and s[k] not in SIGNALS:
                raise ScenarioError(path, f"{key}.{k}",
                                    f"unknown signal {s[k]!r} (known: {', '.join(SIGNALS)})")
        if "relative_to" in s and "tolerance_pct" not in s:
            raise ScenarioError(path, f"{key}.tolerance_pct",
                                "missing value (relative_to needs a tolerance)")
        params = {k: v for k, v in s.items() if k not in SPEC_COMMON | {"signal"}}
        _check_spec_params(path, key, params, duration)
        if "event" in params:
            ev = params["event"]
            if (isinstance(ev, bool) or not isinstance(ev, int) or not 0 <= ev < len(events)
                    or events[ev].kind not in FAULT_KEYS):
                faults = [i for i, e in enumerate(events) if e.kind in FAULT_KEYS]
                raise ScenarioError(path, f"{key}.event", f"must be the index of a fault "
                                    f"event (here: {faults or 'none'}), got {ev!r}")
        specs.append(SpecDef(sname, kind, sig, params, str(s.get("doc", ""))))

    limit = firmware["force_cmd_max_n"]
    for i, e in enumerate(events):
        if EVENT_KINDS[e.kind][0] != "force_cmd_n":
            continue
        peak = abs(e.value) + abs(e.extra.get("amplitude_n", 0.0))
        if peak > limit:  # the drive would refuse it (COMMAND_INVALID): say so before a run
            raise ScenarioError(path, f"events[{i}].force_cmd_n", (
                f"the event commands up to {peak:g} N, beyond firmware.force_cmd_max_n = "
                f"{limit:g} N (the drive refuses such a command); raise the limit"))

    return Scenario(path=path, name=name, description=str(sc.get("description", "")),
                    duration_s=duration, node_id=node_id, plant=plant, firmware=firmware,
                    events=events, specs=specs, source=source, notes=notes,
                    power_cycle=power_cycle, rig=rig, bitrate_bps=bitrate_bps)


def check_bus_bitrate(scn: Scenario, channel: str, bitrate: int, *, realtime: bool,
                      source: str = "from its kernel") -> None:
    """The bitrate check against the bus the run is on: ``bitrate`` is what ``channel``
    runs at (``source``: its kernel, or the rig's configuration). A wall-clock run
    (``realtime``) must fit it; a lockstep run in virtual time is only slowed by a slow
    bus, so it is checked where the scenario names a real bus (scenario.bitrate_bps),
    against the bus's bitrate, not the one named."""
    if not realtime and scn.bitrate_bps is None:
        return
    named = "" if scn.bitrate_bps is None or scn.bitrate_bps == bitrate else (
        f", not the {scn.bitrate_bps:g} the scenario names")
    key = "scenario.bitrate_bps" if scn.bitrate_bps is not None else "firmware.period_s"
    _check_bitrate(scn.path, bitrate, scn.firmware, key,
                   f" ({channel}'s, {source}{named})")


def _parse_event(path: Path, key: str, e: Any, duration: float) -> Event:
    from plant_emulator.timeline import Timeline

    e = _table(path, key, e)
    kind = e.get("kind")
    if kind not in EVENT_KINDS:
        raise ScenarioError(path, f"{key}.kind",
                            f"must be one of {', '.join(EVENT_KINDS)}, got {kind!r}")
    vkey, others = EVENT_KINDS[kind]
    needed = ([vkey] if vkey else []) + list(others)
    f_req, f_opt = FAULT_KEYS.get(kind, (set(), set()))
    _unknown(path, f"{key}.", e, {"at_s", "when", "delay_s", "kind", *needed, *f_req, *f_opt})
    if ("at_s" in e) == ("when" in e):
        raise ScenarioError(path, f"{key}.at_s", "give exactly one of at_s and when")
    at = when = None
    if "at_s" in e:
        at = _num(path, f"{key}.at_s", e["at_s"], nonneg=True)
        if at >= duration:
            raise ScenarioError(path, f"{key}.at_s",
                                f"{at:g} s is not before the end of the run ({duration:g} s)")
    else:
        when = e["when"]
        if not isinstance(when, str) or Timeline.parse_condition(when) is None:
            raise ScenarioError(path, f"{key}.when", "must be 'contact' or '<signal> <op> "
                                "<number>' with signal force_true_n, pos_m, vel_m_per_s or "
                                f"current_a and op >, >=, <, <=; got {when!r}")
    delay = _num(path, f"{key}.delay_s", e.get("delay_s", 0.0), nonneg=True)
    vals: dict[str, float] = {}
    for k in needed:
        if k not in e:
            raise ScenarioError(path, f"{key}.{k}", "missing value")
        vals[k] = _num(path, f"{key}.{k}", e[k],
                       positive=k in ("mass_kg", "duration_s", "frequency_hz", "f0_hz", "f1_hz"),
                       nonneg=k in ("stiffness_n_per_m", "amplitude_n"))
    value = vals.pop(vkey) if vkey else 0.0
    fault = _parse_fault(path, key, kind, e, vals, f_req) if kind in FAULT_KEYS else {}
    if at is not None and "duration_s" in vals and kind in FAULT_KEYS and (
            at + vals["duration_s"] > duration + 1e-9):
        raise ScenarioError(path, f"{key}.duration_s", f"the fault window [{at:g}, "
                            f"{at + vals['duration_s']:g}] s runs past the end ({duration:g} s)")
    return Event(kind, value, at, when, delay, vals, fault)


def _int(path: Path, key: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ScenarioError(path, key, f"must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def _parse_fault(path: Path, key: str, kind: str, e: dict[str, Any], vals: dict[str, float],
                 required: set[str]) -> dict[str, Any]:
    """The non-numeric and optional keys of a bus fault event (checked; ints kept ints)."""
    from plant_emulator.faults import CORRUPTIONS, FAULT_MESSAGES

    for r in sorted(required):
        if r not in e:
            raise ScenarioError(path, f"{key}.{r}", "missing value")
    out: dict[str, Any] = {}
    if "message" in e:
        if e["message"] not in FAULT_MESSAGES:
            raise ScenarioError(path, f"{key}.message", f"must be one of "
                                f"{', '.join(FAULT_MESSAGES)}, got {e['message']!r}")
        out["message"] = e["message"]
    if "corruption" in e:
        if e["corruption"] not in CORRUPTIONS:
            raise ScenarioError(path, f"{key}.corruption", f"must be one of "
                                f"{', '.join(CORRUPTIONS)}, got {e['corruption']!r}")
        out["corruption"] = e["corruption"]
    if "rate" in e:
        r = _num(path, f"{key}.rate", e["rate"], positive=True)
        if r > 1:
            raise ScenarioError(path, f"{key}.rate", f"must lie in (0, 1], got {r:g}")
        out["rate"] = r
    if "seed" in e:
        out["seed"] = _int(path, f"{key}.seed", e["seed"], 0, 2**63 - 1)
    if "n_bits" in e:
        out["n_bits"] = _int(path, f"{key}.n_bits", e["n_bits"], 1, 64)
    if "can_id" in e:
        out["can_id"] = _int(path, f"{key}.can_id", e["can_id"], 0, 0x7FF)
    if "starve" in e:
        if not isinstance(e["starve"], bool):
            raise ScenarioError(path, f"{key}.starve", f"must be true or false, got "
                                f"{e['starve']!r}")
        out["starve"] = e["starve"]
    for k, lo, hi in (("delay_ticks", 1, 10000), ("per_tick", 1, 1000)):
        if k in vals:
            vals[k] = float(_int(path, f"{key}.{k}", e[k], lo, hi))
    return out


def _check_spec_params(path: Path, key: str, p: dict[str, Any], duration: float) -> None:
    for k, v in p.items():
        kk = f"{key}.{k}"
        if k == "window_s":
            if not (isinstance(v, list) and len(v) == 2):
                raise ScenarioError(path, kk, "must be [start_s, end_s]")
            a = _num(path, kk, v[0], nonneg=True)
            b = _num(path, kk, v[1], positive=True)
            if not a < b <= duration + 1e-12:
                raise ScenarioError(path, kk,
                                    f"[{a:g}, {b:g}] must satisfy start < end <= duration_s")
        elif k == "expected":
            if isinstance(v, str):
                if v not in ("ideal", "final", "predicted"):
                    raise ScenarioError(path, kk, "must be a number, 'ideal', 'final' or "
                                        f"'predicted', got {v!r}")
            else:
                _num(path, kk, v)
        elif k == "relative_to":
            if v != "predicted":
                raise ScenarioError(path, kk, f"must be 'predicted', got {v!r}")
        elif k in ("tolerance_pct", "band_pct", "max_ripple_pct"):
            _num(path, kk, v, positive=True)
        elif k in ("max_s", "min_s", "from_s", "max_pct", "max_us", "max_late", "max_missing",
                   "max_malformed", "max_stale"):
            _num(path, kk, v, nonneg=True)
        elif k in ("max", "min"):
            _num(path, kk, v)
        elif k == "max_ticks":
            _int(path, kk, v, 0, 10**9)
        elif k == "reference":
            if v not in ("start", "end"):
                raise ScenarioError(path, kk, f"must be 'start' or 'end' (of the fault "
                                    f"window), got {v!r}")
        elif k == "fault_code":
            codes = fault_codes()
            if v not in codes.values():
                raise ScenarioError(path, kk, f"must be a fault code of the DBC "
                                    f"({', '.join(codes.values())}), got {v!r}")


