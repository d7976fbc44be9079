"""The recorder's own bus listener (can_spool) on real vcan: every frame, both directions,
in the tick that was running when the kernel received it."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest

from hil.recorder import RecorderProcess
from hil.trace.model import open_trace
from plant_emulator.errors import RigError
from plant_emulator.lockstep import CAN_FRAME, TickRecord
from protocols import frame_id
from protocols.codec import MessageCodec
from tests.hil.trace_read import messages, topic_counts

CHANNEL = "vcan3"
TS = 1e-4
pytestmark = pytest.mark.hil
KW = {"bus": CHANNEL, "node_id": 1, "period_s": TS, "metadata": {"scenario": "listener"},
      "attachments": {}}


def _sock() -> socket.socket:
    s = socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    s.bind((CHANNEL,))
    return s


def _row(rec: TickRecord, k: int, wall_ns: int) -> None:
    for col in ("pos_m", "enc_pos_m", "vel_m_per_s", "current_a", "i_ref_a", "force_true_n",
                "force_cmd_n", "mass_kg"):
        getattr(rec, col).append(0.0)
    rec.tick.append(k)
    rec.in_contact.append(False)
    rec.latency_ns.append(0)
    rec.drive_state.append(2)
    rec.wall_ns.append(wall_ns)


def test_every_frame_in_the_tick_it_arrived_in(tmp_path: Path) -> None:
    path = tmp_path / "t.mcap"
    plant, drive = _sock(), _sock()
    sensor, act = MessageCodec("SENSOR"), MessageCodec("ACTUATION")
    s_id, a_id = frame_id("SENSOR", 1), frame_id("ACTUATION", 1)
    rp = RecorderProcess(path, listen=CHANNEL, **KW)
    other = frame_id("UDS_REQUEST", 1)
    plant.send(CAN_FRAME.pack(other, 8, bytes(8)))  # before the loop: tick 0, not counted
    rp.window(start_ns=time.time_ns())
    rec = TickRecord()
    n = 500
    for k in range(n):
        _row(rec, k, time.time_ns())
        plant.send(CAN_FRAME.pack(s_id, 8, sensor.encode({"tick": k, "pos_m": 0.0})))
        drive.recv(16)
        if k % 7:  # some ticks without an answer, as when a fault drops it
            drive.send(CAN_FRAME.pack(a_id, 8, act.encode({"tick": k, "i_ref_a": 0.0,
                                                           "state": 2})))
        if (k + 1) % 100 == 0:
            rp.feed([], rec)
    rp.feed([], rec)
    rp.window(end_ns=time.time_ns())
    res = rp.end_of_bus()
    rp.finish()
    plant.close()
    drive.close()
    n_act = sum(1 for k in range(n) if k % 7)
    assert res.bus is not None
    assert res.bus["kernel_drops"] == 0
    assert res.bus["frames_recorded"] == 1 + n + n_act
    assert (res.bus["window_frames_plant"], res.bus["window_frames_drive"]) == (n, n_act)
    assert res.bus["frames_other"] == 1
    assert topic_counts(path)[f"/can/{CHANNEL}/frames"] == 1 + n + n_act
    trace = open_trace(path)  # log times count from the run's start on the wall clock
    frames = [(r.log_time_ns - trace.origin_ns, r.data)
              for r in trace.records(f"/can/{CHANNEL}/frames")]
    seen = 0
    for log_ns, fr in frames:
        if fr["id"] in (s_id, a_id):
            tick = int(MessageCodec("SENSOR").decode(bytes(fr["data"]))["tick"])  # = ACTUATION's
            assert log_ns == round(tick * TS * 1e9), (tick, log_ns)
            seen += 1
    assert seen == n + n_act
    truth = messages(path, "/plant/truth")
    assert [m["tick"] for m in truth] == list(range(n))
    assert {m["drive_state"] for m in truth} == {2}


def test_a_missing_channel_is_named(tmp_path: Path) -> None:
    with pytest.raises(RigError, match="vcan_nope"):
        RecorderProcess(tmp_path / "t.mcap", listen="vcan_nope", **KW)
