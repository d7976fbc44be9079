"""Small synthetic run traces for the trace tests: RunRecorder fed made-up frames and ticks,
the way a run feeds it, so no CAN is needed."""

from __future__ import annotations

import json
import math
from pathlib import Path

from hil.recorder import RunRecorder
from hil.scenario import load_scenario
from hil.signals import run_signals
from hil.specs import EvalContext, evaluate_all
from plant_emulator.lockstep import RX, TX, Frame, TickRecord
from protocols import frame_id
from protocols.codec import MessageCodec

BASE = """\
[scenario]
description = "synthetic first-order force step"
duration_s = {duration_s}

[plant]
kt_n_per_a = 15.0

[firmware]
period_s = {period_s}
kt_rfob_n_per_a = 15.0
g_dob_rad_per_s = 500.0
g_rfob_rad_per_s = 300.0

[[events]]
at_s = 0.0
kind = "enable"

[[events]]
at_s = 0.0
kind = "force"
force_cmd_n = 0.1

[[specs]]
name = "steady_state"
kind = "steady_state"
signal = "force_true_n"
window_s = [{w0}, {duration_s}]
expected = "ideal"
tolerance_pct = 0.5

[[specs]]
name = "settling"
kind = "settling_time"
signal = "force_true_n"
band_pct = 2.0
expected = "ideal"
max_s = {max_settle}

[[specs]]
name = "estimate"
kind = "stable"
signal = "force_hat_n"
window_s = [{w0}, {duration_s}]
max_ripple_pct = 5.0

[[specs]]
name = "timing"
kind = "timing"
max_missing = 0
max_stale = 0
"""

CHILD = """\
[scenario]
base = "base.toml"
name = "synthetic_step"

[firmware]
mass_rfob_kg = 1.0
"""


def write_scenario(folder: Path, *, duration_s: float = 0.2, period_s: float = 1e-3,
                   max_settle: float = 1.0) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE.format(duration_s=duration_s, period_s=period_s,
                                                  w0=duration_s * 0.75, max_settle=max_settle))
    child = folder / "step.toml"
    child.write_text(CHILD)
    return child


def make_run(folder: Path, *, duration_s: float = 0.2, period_s: float = 1e-3,
             tau_s: float = 0.02, max_settle: float = 1.0, gain: float = 1.0,
             drop_sensor_ticks: tuple[int, ...] = (), block_ticks: int = 50,
             chunk_size: int | None = None, summary: bool = True) -> Path:
    """A run folder with trace.mcap (and summary.json): a first-order force step."""
    scn = load_scenario(write_scenario(folder / "scn", duration_s=duration_s,
                                       period_s=period_s, max_settle=max_settle))
    node = scn.node_id
    ids = {m: frame_id(m, node) for m in ("COMMAND", "SENSOR", "ACTUATION", "STATUS",
                                          "STATUS_COUNTERS", "TELEMETRY_FORCE",
                                          "TELEMETRY_CTRL")}
    codec = {m: MessageCodec(m) for m in ids}
    meta = {"scenario": scn.name, "scenario_file": str(scn.path), "channel": "vcan9",
            "node_id": str(node), "period_s": repr(period_s), "firmware_version": "1.0.0"}
    rec = RunRecorder(folder / "trace.mcap", bus="vcan9", node_id=node, period_s=period_s,
                      metadata=meta, attachments={scn.path.name: scn.source})
    if chunk_size is not None:  # small chunks: many cut points in a small file
        rec._w.chunk_size = chunk_size
    for e in scn.events:
        rec.event(e.at_s, e.kind, e.label)
    rec.log(0.0, "info", "synthetic run")

    record = TickRecord()
    all_ticks = TickRecord()
    frames: list[Frame] = []
    n_tx = n_rx = 0
    missing = 0
    last_sensor: int | None = None
    f_cmd = 0.1
    wall = 1_000_000_000
    seq = 1

    def put(k: int, name: str, values: dict[str, float], direction: int) -> None:
        nonlocal n_tx, n_rx, wall
        wall += 1000
        frames.append(Frame(k, wall, ids[name], codec[name].encode(values), direction))
        if direction == TX:
            n_tx += 1
        else:
            n_rx += 1

    for k in range(scn.n_ticks):
        t = k * period_s
        force = gain * f_cmd * (1 - math.exp(-t / tau_s))
        if k == 0:
            put(k, "COMMAND", {"mode": 1, "seq": seq, "force_cmd_n": f_cmd}, TX)
        if k not in drop_sensor_ticks:
            put(k, "SENSOR", {"tick": k, "pos_m": force / 400.0}, TX)
            if last_sensor is not None:
                missing += k - last_sensor - 1
            last_sensor = k
        i_ref = force / 15.0
        put(k, "ACTUATION", {"tick": k, "i_ref_a": i_ref, "state": 2}, RX)
        put(k, "TELEMETRY_FORCE", {"tick_lo": k & 0xFFFF, "force_hat_n": force * 0.999,
                                   "dist_hat_n": force}, RX)
        put(k, "TELEMETRY_CTRL", {"tick_lo": k & 0xFFFF, "acc_ref_m_per_s2": 0.01,
                                  "exec_time_us": 3.5}, RX)
        if k % 20 == 0:
            put(k, "STATUS", {"state": 2, "fw_major": 1, "heartbeat": (k // 20) & 0xFF,
                              "tick_lo": k & 0xFFFF}, RX)
            put(k, "STATUS_COUNTERS", {"missing": missing}, RX)
        for r in (record, all_ticks):
            r.tick.append(k)
            r.pos_m.append(force / 400.0)
            r.enc_pos_m.append(force / 400.0)
            r.vel_m_per_s.append(0.0)
            r.current_a.append(i_ref)
            r.i_ref_a.append(i_ref)
            r.force_true_n.append(force)
            r.force_cmd_n.append(f_cmd)
            r.mass_kg.append(1.0)
            r.in_contact.append(True)
            r.latency_ns.append(0)
        if (k + 1) % block_ticks == 0 or k == scn.n_ticks - 1:
            rec.write_block(frames, record)
            frames.clear()
            record = TickRecord()
    res = rec.result()
    ms = evaluate_all(scn, run_signals(period_s, all_ticks, res.telemetry),
                      EvalContext(counters=res.counters))
    rec.verdicts(scn.duration_s, [m.to_dict() for m in ms])
    rec.finish()
    if summary:
        (folder / "summary.json").write_text(json.dumps({
            "scenario": scn.name, "metrics": {"frames_tx": n_tx, "frames_rx": n_rx},
            "measurements": [m.to_dict() for m in ms],
            "trace": str(folder / "trace.mcap")}, indent=2))
    return folder / "trace.mcap"
