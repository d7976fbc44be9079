"""`check`: judge the specs again on a stored trace, as the run did on its live signals."""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil import predictions
from hil.errors import ScenarioError
from hil.scenario import Scenario, parse_scenario, scenario_table_from_source
from hil.signals import SIGNALS, RunSignals
from hil.specs import EvalContext, Measurement, evaluate_all
from hil.trace.errors import TraceError
from hil.trace.format import (
    DBC_ATTACHMENT,
    DECODED_INFIX,
    LOOP_META_NAME,
    TELEMETRY_TOPIC,
    TRUTH_TOPIC,
    VERDICTS_TOPIC,
)
from hil.trace.model import Trace
from protocols import frame_id
from protocols.codec import MessageCodec


def trace_signals(trace: Trace) -> RunSignals:
    """RunSignals as the run built them: plant truth per tick (with the current reference
    and the drive state the plant held), drive telemetry per tick."""
    sig = RunSignals(trace.period_s)
    held = ("i_ref_a", "drive_state")
    for topic, source_ok in ((TRUTH_TOPIC, lambda src, name: src in ("plant", "host")
                              or name in held),
                             (TELEMETRY_TOPIC, lambda src, name: src == "drive"
                              and name not in held)):
        recs = trace.records(topic)
        if not recs:
            continue
        ticks = np.array([r.data["tick"] for r in recs], dtype=float)
        for name, (src, _, _) in SIGNALS.items():
            if source_ok(src, name) and name in recs[0].data:
                sig.put(name, ticks, np.array([_num(r.data.get(name)) for r in recs]))
    return sig


def _num(v: Any) -> float:
    return math.nan if v is None else float(v)


def trace_scenario_table(trace: Trace) -> tuple[str, dict[str, Any]]:
    """(attachment name, merged scenario table) of the scenario file attached to the trace."""
    want = Path(trace.run_meta.get("scenario_file", "")).name
    atts = [a for a in trace.scan.attachments if a.name != DBC_ATTACHMENT
            and (a.media_type == "application/toml" or a.name.endswith(".toml"))]
    if not atts:
        raise TraceError(trace.path, "no scenario file attached to the trace: give a "
                         "scenario file as SPECFILE")
    att = next((a for a in atts if a.name == want), atts[0])
    return att.name, scenario_table_from_source(f"{trace.path}#{att.name}", att.data,
                                                          att.name)


def _overrides(trace: Trace) -> dict[str, Any]:
    """`--set` values of the run, when the trace's metadata records them (key `overrides`)."""
    text = trace.run_meta.get("overrides")
    if not text:
        return {}
    try:
        out = json.loads(text)
    except json.JSONDecodeError as e:
        raise TraceError(trace.path, f"metadata overrides is not JSON: {e}") from e
    return out if isinstance(out, dict) else {}


def load_check_scenario(trace: Trace, specfile: Path | None) -> Scenario:
    """The run's scenario from the trace, with SPECFILE's specs when one is given.

    SPECFILE may be a whole scenario file or hold only [[specs]]; a trace without an
    attached scenario takes all of SPECFILE.
    """
    spec_raw: dict[str, Any] | None = None
    if specfile is not None:
        try:
            spec_raw = tomllib.loads(specfile.read_text())
        except OSError as e:
            raise ScenarioError(specfile, "", f"cannot read: {e.strerror}") from e
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ScenarioError(specfile, "", f"not valid TOML: {e}") from e
    try:
        name, raw = trace_scenario_table(trace)
        where = Path(f"{trace.path}#{name}")
    except TraceError:
        if specfile is None:
            raise
        from hil.scenario import load_scenario
        return load_scenario(specfile)
    for dotted, value in _overrides(trace).items():
        *parents, leaf = dotted.split(".")
        d = raw
        for p in parents:
            d = d.setdefault(p, {})
        d[leaf] = value
    if spec_raw is not None:
        raw["specs"] = spec_raw.get("specs", [])
        where = specfile  # a problem in the specs is a problem of SPECFILE
    return parse_scenario(where, raw)


@dataclass
class CheckResult:
    scenario: Scenario
    measurements: list[Measurement]
    stored: dict[str, dict[str, Any]]  # spec name -> the run's /hil/verdicts row
    differences: list[str]


def same_value(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def trace_context(trace: Trace, scn: Scenario) -> EvalContext:
    """What the run gave the specs besides the signals, rebuilt from the trace: the
    drive's last STATUS_COUNTERS, the stale ACTUATIONs (the loop's count in metadata
    forcehil.loop, else those answering another tick than the SENSOR of the tick they
    arrived in) and the prediction (the run folder's, else
    computed again)."""
    counters: dict[str, float] = {}
    status: list[tuple[int, dict[str, float]]] = []
    stale = 0
    period = trace.period_s
    act_id = frame_id("ACTUATION", trace.node_id)
    act = MessageCodec("ACTUATION", trace.node_id)
    mask = act.signal("tick").mask
    for topic in trace.topics:
        if topic.endswith(DECODED_INFIX + "STATUS_COUNTERS"):
            recs = trace.records(topic)
            if recs:
                counters = {k: v for k, v in recs[-1].data.items() if k != "tick"}
        elif topic.endswith(DECODED_INFIX + "STATUS"):
            status = [(int(r.data["tick"]), {k: v for k, v in r.data.items() if k != "tick"})
                      for r in trace.records(topic)]
    for topic in trace.frame_topics:
        for r in trace.records(topic):
            d = r.data
            tick = round(r.log_time_s / period)
            if d.get("id") == act_id and len(d.get("data", [])) == 8 and tick < scn.n_ticks:
                data = bytes(d["data"])
                if act.e2e_problem(data) is not None or \
                        int(act.decode(data)["tick"]) != tick & mask:
                    stale += 1
    loop = trace.metadata.get(LOOP_META_NAME, {})
    if "stale_actuations" in loop:  # the loop's own count: bus faults make frames ambiguous
        stale = int(loop["stale_actuations"])
    prediction = None
    if predictions.needs_prediction(scn):
        prediction = predictions.load(scn, trace.path.parent) or predictions.compute(scn)
    return EvalContext(prediction=prediction, counters=counters, status=status,
                       stale_actuations=stale)


def check(trace: Trace, specfile: Path | None = None) -> CheckResult:
    scn = load_check_scenario(trace, specfile)
    ms = evaluate_all(scn, trace_signals(trace), trace_context(trace, scn))
    stored = {r.data.get("name", ""): r.data for r in trace.records(VERDICTS_TOPIC)}
    diffs = []
    for m in ms:
        row = stored.get(m.name)
        if row is None:
            continue
        if row.get("outcome") != m.outcome or not same_value(row.get("value"), m.value):
            diffs.append(f"{m.name}: the run said {row.get('outcome')} "
                         f"({row.get('value')!r}), the trace gives {m.outcome} ({m.value!r})")
    return CheckResult(scn, ms, stored, diffs)
