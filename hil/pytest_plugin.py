"""pytest plugin: tests of the drive written in Python, in SIL or over a real bus.

Registered through the ``pytest11`` entry point, so any project with forcehil installed
gets it (docs/pytest-plugin.md is its manual)::

    def test_force_step(hil_rig):
        hil_rig.scenario("paper/table1/ktn1.0_mn1.0.toml")  # shipped, or beside this file
        r = hil_rig.run(0.3, force_cmd_n=0.1,
                        events=[{"at_s": 0.15, "kind": "mass", "mass_kg": 1.2}])
        assert r.verdict != "ERROR"
        assert r.measure({"name": "ss", "kind": "steady_state", "signal": "force_true_n",
                          "window_s": [0.25, 0.3], "expected": "ideal",
                          "tolerance_pct": 5}).outcome == "PASS"

The rig (``--hil-mode`` or the ini key ``hil_mode``):

- ``sil``: the drive's C core in process (hil.sil.run_sil), no bus needed;
- ``hil``: the firmware process (or an external drive) and the plant over SocketCAN
  (hil.run.run_scenario, as `hil run` does) on the rig of ``--hil-rig``, ``--hil-channel``,
  ``--hil-interface`` ... (``RIG_OPTIONS``, each also an ini key: ``hil_channel`` ...; unset:
  python-can's configuration, else vcan0); where that channel is not a CAN interface here,
  the rig's tests are skipped with the reason;
- ``auto`` (default): ``hil`` where the channel is a CAN interface, else ``sil``.
Tests that run over a bus get the ``hil`` marker. ``--hil-out DIR`` keeps the run folders.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:  # the harness is imported on use: pytest loads this plugin everywhere
    from hil.outcome import RunOutcome
    from hil.scenario import Scenario
    from hil.signals import RunSignals
    from hil.specs import EvalContext, Measurement, SpecDef

RIG_FIXTURES = ("hil_rig", "hil_rig_session")
DEFAULT_SCENARIO = Path("paper/table1/ktn1.0_mn1.0.toml")  # a shipped one (hil.paths)
RIG_MODES = ("auto", "sil", "hil")
TABLE_ORDER = ("scenario", "plant", "firmware")
ARRAY_ORDER = ("events", "specs")


# --- scenarios from Python values (no CAN: unit-tested on the host) ------------------------

def scenario_table(src: Path | str | dict[str, Any]) -> dict[str, Any]:
    """The merged scenario table of a file (its base applied) or a copy of a dict."""
    from hil.scenario import load_scenario, scenario_table_from_source

    if isinstance(src, dict):
        return copy.deepcopy(src)
    scn = load_scenario(src)  # checks the file, and reads its base
    return scenario_table_from_source(scn.path, scn.source)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else
                                                  ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as a TOML value")


def to_toml(table: dict[str, Any]) -> str:
    """TOML text of a scenario table (tables of scalars, arrays of tables), so that the
    trace carries a scenario file that `hil trace check` and `hil run` read back."""
    out: list[str] = []
    for key in (*TABLE_ORDER, *(k for k in table if k not in TABLE_ORDER + ARRAY_ORDER)):
        if key in table:
            out.append(f"[{key}]")
            out += [f"{k} = {_toml_value(v)}" for k, v in table[key].items()]
            out.append("")
    for key in ARRAY_ORDER:
        for item in table.get(key, []):
            out.append(f"[[{key}]]")
            out += [f"{k} = {_toml_value(v)}" for k, v in item.items()]
            out.append("")
    return "\n".join(out)


def _is_force_cmd(e: dict[str, Any]) -> bool:
    return str(e.get("kind", "")).startswith("force")


def build_table(table: dict[str, Any], *, duration_s: float | None = None,
                force_cmd_n: float | None = None, events: list[dict[str, Any]] | None = None,
                specs: list[dict[str, Any]] | None = None, name: str | None = None,
                sets: dict[str, Any] | None = None) -> dict[str, Any]:
    """A run's table from a scenario's.

    ``force_cmd_n``: the scenario's force-command events become one step at t = 0 (the
    drive enabled at 0 if nothing enables it). ``events`` are added to the timeline.
    ``specs`` replace the scenario's; without them a new ``duration_s`` drops them (they
    were written for the scenario's duration). ``sets``: dotted keys, as `hil run --set`.
    """
    raw = copy.deepcopy(table)
    raw.setdefault("scenario", {}).pop("base", None)
    for dotted, value in (sets or {}).items():
        *parents, leaf = dotted.split(".")
        d = raw
        for p in parents:
            d = d.setdefault(p, {})
        d[leaf] = value
    sc = raw["scenario"]
    if duration_s is not None and duration_s != sc.get("duration_s"):
        sc["duration_s"] = float(duration_s)
        if specs is None:
            raw["specs"] = []
    if name is not None:
        sc["name"] = name
    evs = list(raw.get("events", []))
    if force_cmd_n is not None:
        evs = [e for e in evs if not _is_force_cmd(e)]
        if not any(e.get("kind") == "enable" for e in evs):
            evs.insert(0, {"at_s": 0.0, "kind": "enable"})
        evs.append({"at_s": 0.0, "kind": "force", "force_cmd_n": float(force_cmd_n)})
    evs += [dict(e) for e in events or []]
    raw["events"] = evs
    if specs is not None:
        raw["specs"] = [dict(s) for s in specs]
    return raw


def build_scenario(raw: dict[str, Any], path: Path) -> Scenario:
    """Check the table as a scenario file is checked (ScenarioError names the key)."""
    from hil.scenario import parse_scenario

    text = to_toml(raw)
    return parse_scenario(path, raw, text.encode())


def parse_spec(table: dict[str, Any], spec: dict[str, Any], path: Path) -> SpecDef:
    """A SpecDef from a dict, checked against the run's scenario (signals, windows)."""
    from hil.scenario import parse_scenario

    raw = {**copy.deepcopy(table), "specs": [dict(spec)]}
    return parse_scenario(path, raw).specs[0]


# --- results and the rig -------------------------------------------------------------------

@dataclass
class HilResult:
    """One run: its scenario, the outcome of run_scenario, the signals from its trace."""

    scenario: Scenario
    table: dict[str, Any]
    out_dir: Path
    outcome: RunOutcome | None = None
    _signals: RunSignals | None = field(default=None, repr=False)

    @property
    def verdict(self) -> str:
        return "?" if self.outcome is None else self.outcome.verdict

    @property
    def error(self) -> str | None:
        return None if self.outcome is None else self.outcome.error

    @property
    def measurements(self) -> list[Measurement]:
        return [] if self.outcome is None else self.outcome.measurements

    @property
    def trace_path(self) -> Path:
        return self.out_dir / "trace.mcap"

    @cached_property
    def signals(self) -> RunSignals:
        """Plant truth and drive telemetry as the trace stored them."""
        if self._signals is not None:
            return self._signals
        from hil.trace.model import open_trace
        from hil.trace.rejudge import trace_signals

        return trace_signals(open_trace(self.trace_path))

    def prediction(self) -> dict[str, Any]:
        """The sampled-data model's prediction (prediction.json), computed if not there."""
        from hil import predictions

        p = predictions.prepare(self.scenario, self.out_dir, force=True, in_vm_too=True)
        assert p is not None
        return p

    def _context(self, scn: Scenario) -> EvalContext:
        from hil import predictions
        from hil.specs import EvalContext

        if self.trace_path.exists():
            from hil.trace.model import open_trace
            from hil.trace.rejudge import trace_context

            ctx = trace_context(open_trace(self.trace_path), scn)
        else:
            ctx = EvalContext()
        if ctx.prediction is None and predictions.needs_prediction(scn):
            ctx.prediction = self.prediction()
        return ctx

    def measure(self, spec: dict[str, Any]) -> Measurement:
        """Judge one spec (a dict as a [[specs]] table) on this run's signals."""
        from dataclasses import replace

        from hil.specs import evaluate

        sd = parse_spec(self.table, spec, self.scenario.path)
        scn = replace(self.scenario, specs=[sd])
        return evaluate(sd, scn, self.signals, self._context(scn))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")[:80] or "run"


class HilRig:
    """Runs scenarios on one rig (``mode`` "sil" or "hil"); ``scenario()`` picks the one
    ``run()`` starts from."""

    def __init__(self, channel: str, out_dir: Path, root: Path | None = None,
                 mode: str = "hil", *, drive: str = "spawn", node_id: int | None = None,
                 board_id: int | None = None) -> None:
        if mode not in ("sil", "hil"):
            raise ValueError(f"rig mode must be sil or hil, got {mode!r}")
        self.channel = channel
        self.drive = drive  # hil: spawn the Linux firmware, or an external drive on the bus
        self.node_id = node_id  # None: the scenario's
        self.board_id = board_id  # external: the board it must report
        self.out_dir = out_dir
        self.root = root  # relative scenario paths are tried here first (the test's folder)
        self.mode = mode
        self._table: dict[str, Any] | None = None
        self._runs = 0

    def resolve(self, src: Path | str) -> Path:
        """A scenario path: absolute, else beside the test (``root``), else from the working
        folder, else a shipped scenario (``paper/...``; see hil.paths.resolve_scenario)."""
        from hil.paths import resolve_scenario

        p = Path(src)
        if not p.is_absolute() and self.root is not None and (self.root / p).exists():
            return self.root / p
        return resolve_scenario(p)

    def scenario(self, src: Path | str | dict[str, Any], **sets: Any) -> Scenario:
        """Start from a scenario file (see ``resolve``) or a table; ``sets``: dotted keys
        with '__' for '.', e.g. plant__mass_kg=0.9."""
        table = scenario_table(src if isinstance(src, dict) else self.resolve(src))
        self._table = build_table(table, sets={k.replace("__", "."): v
                                               for k, v in sets.items()})
        return build_scenario(self._table, self.out_dir / "scenario.toml")

    def run(self, duration_s: float | None = None, *, force_cmd_n: float | None = None,
            events: list[dict[str, Any]] | None = None,
            specs: list[dict[str, Any]] | None = None, name: str | None = None,
            ack_timeout_s: float | None = None) -> HilResult:
        """One run from the scenario picked last (the default one if none): its duration,
        a force step at 0, added events, specs that replace the scenario's. The run folder
        holds trace.mcap, summary.json and the scenario.toml that `hil run` reruns."""
        from hil.run import run_scenario
        from hil.sil import run_sil

        if self._table is None:
            self.scenario(DEFAULT_SCENARIO)
        assert self._table is not None
        self._runs += 1
        base_name = str(self._table.get("scenario", {}).get("name", "run"))
        name = name or f"{base_name}_{self._runs}"
        out = self.out_dir / _slug(name)
        out.mkdir(parents=True, exist_ok=True)
        raw = build_table(self._table, duration_s=duration_s, force_cmd_n=force_cmd_n,
                          events=events, specs=specs, name=name)
        path = out / "scenario.toml"
        path.write_text(to_toml(raw))  # to rerun it with `hil run`
        scn = build_scenario(raw, path)
        if self.node_id is not None:
            scn = dataclasses.replace(scn, node_id=self.node_id)
        if self.mode == "sil":
            outcome = run_sil(scn, out).outcome
        else:
            outcome = run_scenario(scn, out, channel=self.channel,
                                   ack_timeout_s=ack_timeout_s, drive=self.drive,
                                   expect_board_id=self.board_id)
        return HilResult(scn, raw, out, outcome)


# --- pytest hooks and fixtures -------------------------------------------------------------

def pytest_addoption(parser: pytest.Parser) -> None:
    g = parser.getgroup("hil", "forcehil rig")
    g.addoption("--hil-mode", default=None, choices=RIG_MODES,
                help="sil (no bus), hil (over --hil-channel; skipped where it is not a CAN "
                "interface) or auto: hil where the channel is a CAN interface, else sil "
                "(default: the ini key hil_mode, else auto)")
    for key, what in RIG_OPTIONS.items():
        flag = "--hil-" + key.replace("_", "-")
        g.addoption(flag, default=None, help=f"{what} (default: the ini key hil_{key})")
        parser.addini(f"hil_{key}", f"{what} (as {flag})", default="")
    g.addoption("--hil-out", default=None, type=Path,
                help="keep the run folders (trace.mcap, summary.json) under this folder")
    parser.addini("hil_mode", "forcehil rig: auto, sil or hil (as --hil-mode)", default="auto")


# the rig's options, as `hil run` has them (hil.rig): --hil-KEY and the ini key hil_KEY
RIG_OPTIONS = {
    "rig": "a rig file (a TOML [rig] table), under the options below",
    "interface": "python-can interface of the hil rig (unset: python-can's configuration)",
    "channel": "channel of the hil rig (unset: python-can's configuration, else vcan0)",
    "bitrate": "bitrate of the hil rig's bus",
    "fd": "CAN FD on the hil rig's bus (true/false)",
    "data_bitrate": "CAN FD data bitrate",
    "bus_kwargs": "more python-can bus arguments, KEY=VALUE separated by spaces",
    "node_id": "the drive's node id (default: the scenario's)",
    "drive": "spawn (the harness starts the Linux firmware) or external",
    "board_id": "external drive: the board id it must report (hex or int)",
}


def rig_from_options(get: Any) -> Any:  # -> hil.rig.Rig
    """The rig from ``get(key)`` (an option, else its ini key; None or "" unset), over
    the rig file it names; a bad value is a usage error naming the option."""
    from hil.errors import HilError
    from hil.rig import Rig, board_id_arg, load_rig_file, parse_rig_table

    given: dict[str, Any] = {}
    for key in RIG_OPTIONS:
        v = get(key)
        if v is None or (isinstance(v, str) and not v.strip()):
            continue
        v = str(v).strip()
        name = f"--hil-{key.replace('_', '-')} / hil_{key}"
        try:
            if key in ("bitrate", "data_bitrate", "node_id"):
                given[key] = int(v, 0)
            elif key == "board_id":
                given[key] = board_id_arg(v)
            elif key == "fd":
                if v.lower() not in ("true", "false", "1", "0"):
                    raise ValueError("must be true or false")
                given[key] = v.lower() in ("true", "1")
            elif key == "bus_kwargs":
                pairs = [kv.partition("=") for kv in v.split()]
                if any(not k or not sep for k, sep, _ in pairs):
                    raise ValueError("must be KEY=VALUE pairs")
                given[key] = {k: x for k, _, x in pairs}
            else:
                given[key] = v
        except (ValueError, argparse.ArgumentTypeError) as e:
            raise pytest.UsageError(f"{name} = {v!r}: {e}") from None
    try:
        rig_file = given.pop("rig", None)
        layers = [("pytest options (--hil-* / hil_*)",
                   parse_rig_table("pytest options (--hil-* / hil_*)", given, prefix=""))]
        if rig_file is not None:
            layers.append((rig_file, load_rig_file(Path(rig_file))))
        rig = Rig.merge(layers)
        rig.check()
    except HilError as e:
        raise pytest.UsageError(str(e)) from None
    return rig


@dataclass(frozen=True)
class RigChoice:
    """The rig a session's tests get: the mode asked for, the one run, and why."""

    asked: str
    mode: str  # "sil", "hil", or "none" (hil asked for, no bus here: the tests skip)
    channel: str
    why: str
    drive: str = "spawn"
    node_id: int | None = None
    board_id: int | None = None


def choose_rig(asked: str, channel: str | None, drive: str = "spawn",
               node_id: int | None = None, board_id: int | None = None,
               no_bus: str | None = None) -> RigChoice:
    """``asked`` (auto, sil, hil) on this machine: is ``channel`` a CAN interface here?
    ``no_bus``: why the rig's bus cannot carry a run (hil.rig.Rig.run_channel)."""
    if asked not in RIG_MODES:
        raise pytest.UsageError(f"hil_mode = {asked!r}: must be one of {', '.join(RIG_MODES)}")
    if asked == "sil":
        return RigChoice(asked, "sil", channel or "", "asked for sil")
    if no_bus is not None or channel is None:
        why = no_bus or "no channel"
        if asked == "hil":
            return RigChoice(asked, "none", "", f"--hil-mode hil: {why}")
        return RigChoice(asked, "sil", "", f"auto: {why}, so sil")
    from hil.vcan.native import can_sockets_available, interface_is_can

    if not can_sockets_available():
        why = f"no SocketCAN channel {channel!r} here: this kernel has no PF_CAN sockets"
    elif not interface_is_can(channel):
        why = f"no SocketCAN channel {channel!r} here: not a CAN interface"
    else:
        return RigChoice(asked, "hil", channel, f"{channel} is a CAN interface", drive,
                         node_id, board_id)
    if asked == "hil":
        return RigChoice(asked, "none", channel, f"--hil-mode hil: {why} (bring it up, e.g. "
                         "`ip link add dev vcan0 type vcan`, run through `python -m hil.vcan "
                         "exec -- pytest`, or use --hil-mode sil)")
    return RigChoice(asked, "sil", channel, f"auto: {why}, so sil")


def _rig_choice(config: pytest.Config) -> RigChoice:
    choice = getattr(config, "_forcehil_rig", None)
    if choice is None:
        from hil.rig import BusOpenError

        asked = config.getoption("--hil-mode") or str(config.getini("hil_mode")).strip()
        rig = rig_from_options(lambda k: config.getoption("--hil-" + k.replace("_", "-"))
                               or config.getini(f"hil_{k}"))
        channel: str | None = None
        no_bus = None
        try:
            channel = rig.run_channel("the pytest plugin")
        except BusOpenError as e:
            no_bus = str(e)
        choice = choose_rig(asked or "auto", channel, rig.drive, rig.node_id, rig.board_id,
                            no_bus)
        config._forcehil_rig = choice  # type: ignore[attr-defined]
    return choice


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "hil: needs real SocketCAN (vcan); run through "
                            "`python -m hil.vcan exec`")


def pytest_report_header(config: pytest.Config) -> str:
    c = _rig_choice(config)
    return f"forcehil rig: {c.mode} ({c.why})"


@pytest.hookimpl(tryfirst=True)  # before conftest hooks that act on the hil marker
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    uses_rig = [i for i in items if any(f in getattr(i, "fixturenames", ()) for f in RIG_FIXTURES)]
    if not uses_rig or _rig_choice(config).mode == "sil":
        return
    for item in uses_rig:  # over a bus: the hil marker selects or deselects them (-m hil)
        if item.get_closest_marker("hil") is None:
            item.add_marker(pytest.mark.hil)


@pytest.fixture(scope="session")
def hil_mode(pytestconfig: pytest.Config) -> str:
    """The rig the session runs: "sil" or "hil" (from --hil-mode / the ini key hil_mode;
    auto picks hil where the channel is a CAN interface). Where hil was asked for and the
    bus is not here, the tests that use it are skipped with the reason."""
    c = _rig_choice(pytestconfig)
    if c.mode == "none":
        pytest.skip(c.why)
    return c.mode


@pytest.fixture(scope="session")
def hil_channel(pytestconfig: pytest.Config) -> str:
    """The SocketCAN channel of the hil rig (--hil-channel / hil_channel, a rig file or
    python-can's configuration; else vcan0)."""
    return _rig_choice(pytestconfig).channel


def _out(config: pytest.Config, fallback: Path, sub: str) -> Path:
    keep = config.getoption("--hil-out")
    return Path(keep) / _slug(sub) if keep else fallback


@pytest.fixture(scope="session")
def hil_firmware() -> Path:
    """The firmware executable (hil rig), built once into forcehil's build folder if
    needed; $FORCEHIL_FIRMWARE names another."""
    from hil.firmware import firmware_path

    return firmware_path(build=True)


def _prepare(mode: str) -> None:
    """Build what the rig runs once, before its first test's clock starts."""
    if mode == "sil":
        from hil.sil import library_path

        library_path()
    else:
        from hil.firmware import firmware_path

        firmware_path(build=True)


@pytest.fixture
def hil_rig(request: pytest.FixtureRequest, tmp_path: Path, hil_mode: str,
            hil_channel: str) -> Iterator[HilRig]:
    """A rig for one test, in the session's mode (``hil_mode``). Relative scenario paths
    are found beside the test file first, then among the shipped scenarios. Its runs go
    to the test's tmp_path (or under --hil-out)."""
    _prepare(hil_mode)
    c = _rig_choice(request.config)
    yield HilRig(hil_channel, _out(request.config, tmp_path, request.node.name),
                 root=request.path.parent, mode=hil_mode, drive=c.drive, node_id=c.node_id,
                 board_id=c.board_id)


@pytest.fixture(scope="session")
def hil_rig_session(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory,
                    hil_mode: str, hil_channel: str) -> Iterator[HilRig]:
    """One rig shared by the session's tests (runs numbered in order); relative scenario
    paths are found from the working folder, then among the shipped scenarios."""
    _prepare(hil_mode)
    c = _rig_choice(request.config)
    yield HilRig(hil_channel, _out(request.config, tmp_path_factory.mktemp("hil"), "session"),
                 mode=hil_mode, drive=c.drive, node_id=c.node_id, board_id=c.board_id)
