"""A recorder that dies leaves the run's journal and the listener's spool: the trace is
written anew from them, every spooled frame and truth row (issue 11, item 4)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hil.cli import main
from hil.journal import JournalWriter, journal_path, read_journal, spool_path
from hil.recorder import SPOOL_END, SPOOL_HEAD, SPOOL_MAGIC, SPOOL_REC, rebuild
from hil.trace.model import open_trace
from hil.trace.verify import verify
from plant_emulator.errors import RigError
from plant_emulator.lockstep import TickRecord
from protocols import frame_id
from protocols.codec import MessageCodec

TS = 1e-4
T0 = 1_700_000_000_000_000_000  # CLOCK_REALTIME of tick 0
TICK_NS = 50_000  # wall time a tick took
KW = {"bus": "vcan0", "node_id": 1, "period_s": TS,
      "metadata": {"scenario": "rebuild", "channel": "vcan0", "node_id": "1",
                   "period_s": repr(TS)},
      "attachments": {"s.toml": b"[scenario]\nname = 'rebuild'\n"}}


def _spool(path: Path, n_ticks: int, end: bool) -> int:
    """SENSOR and ACTUATION of every tick, as can_spool writes them; the frame count."""
    sensor, act = MessageCodec("SENSOR"), MessageCodec("ACTUATION")
    recs = np.zeros(2 * n_ticks + (1 if end else 0), SPOOL_REC)
    for k in range(n_ticks):
        for j, (cid, data) in enumerate((
                (frame_id("SENSOR", 1), sensor.encode({"tick": k, "pos_m": 0.0})),
                (frame_id("ACTUATION", 1), act.encode({"tick": k, "i_ref_a": 0.0,
                                                       "state": 2})))):
            r = recs[2 * k + j]
            r["ts"] = T0 + k * TICK_NS + 10_000 * (j + 1)
            r["can_id"] = cid
            r["len"] = len(data)
            r["data"] = np.void(bytes(data).ljust(8, b"\0"))
    if end:
        recs[-1]["kind"] = SPOOL_END
        recs[-1]["can_id"] = 2 * n_ticks
        recs[-1]["ts"] = T0 + n_ticks * TICK_NS
    path.write_bytes(SPOOL_HEAD.pack(SPOOL_MAGIC, T0 - 1000) + recs.tobytes())
    return 2 * n_ticks


def _journal(trace: Path, n_ticks: int, block: int = 500, finished_loop: bool = True) -> None:
    j = JournalWriter(journal_path(trace), KW)
    j.write(("log", 0.0, "info", "run rebuild", "hil"))
    j.write(("window", T0 - 500, None))
    j.write(("event", 0.0, "force", "force force_cmd_n=0.1"))
    for k0 in range(0, n_ticks, block):
        rec = TickRecord()
        for k in range(k0, min(n_ticks, k0 + block)):
            rec.append_at_rest(k, T0 + k * TICK_NS)
            rec.drive_state.append(2)
        j.write(("block", [], rec))
    if finished_loop:
        j.write(("window", None, T0 + n_ticks * TICK_NS))
        j.write(("loop", {"ticks": n_ticks, "frames_tx": n_ticks, "frames_rx": n_ticks,
                          "stale_actuations": 0}))
    j.close()


def test_recover_rebuilds_an_empty_trace_from_journal_and_spool(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]
                                                               ) -> None:
    trace = tmp_path / "trace.mcap"
    trace.write_bytes(b"")  # the recorder was killed before its first chunk
    n = 2300
    frames = _spool(spool_path(trace), n, end=True)
    _journal(trace, n)
    assert main(["trace", "recover", str(trace)]) == 0
    out = capsys.readouterr().out
    assert "rebuilt" in out and "journal" in out
    rec = tmp_path / "trace.recovered.mcap"
    rep = verify(rec)
    assert rep.ok, rep.problems
    assert any("rebuilt from trace.journal, trace.spool" in n for n in rep.notes)
    t = open_trace(rec)
    assert t.count("/can/vcan0/frames") == frames
    assert [r.data["tick"] for r in t.records("/plant/truth")] == list(range(n))
    assert t.count("/scenario/events") == 1
    bus = {k: json.loads(v) for k, v in t.metadata["forcehil.bus"].items()}
    assert bus["frames_recorded"] == frames and bus["listener_end_record"] is True
    assert (bus["window_frames_plant"], bus["window_frames_drive"]) == (n, n)
    # each frame in the tick that was running when it arrived
    sensor_id = frame_id("SENSOR", 1)
    for r in t.records("/can/vcan0/frames")[::97]:
        if r.data["id"] == sensor_id:
            tick = MessageCodec("SENSOR").decode(bytes(r.data["data"]))["tick"]
            assert r.log_time_ns - t.origin_ns == round(tick * TS * 1e9)


def test_a_cut_journal_and_a_spool_without_end_record(tmp_path: Path) -> None:
    # the harness was killed too: its journal ends inside a record, the listener was killed
    trace = tmp_path / "trace.mcap"
    n = 1200
    _spool(spool_path(trace), n, end=False)
    _journal(trace, n, block=400, finished_loop=False)
    jp = journal_path(trace)
    jp.write_bytes(jp.read_bytes()[:-100])  # the last block is cut
    assert [m[0] for m in read_journal(jp)] == ["init", "log", "window", "event", "block",
                                                "block"]
    res = rebuild(trace)
    assert res.counts["/plant/truth"] == 800
    assert res.bus is not None and res.bus["listener_end_record"] is False
    # every spooled frame is kept, also those after the last truth row that got through
    assert res.counts["/can/vcan0/frames"] == 2 * n
    rep = verify(trace)
    assert any("no end record" in p for p in rep.problems), rep.problems
    assert any("never closed" in n for n in rep.notes)


def test_rebuild_without_a_journal_says_so(tmp_path: Path) -> None:
    trace = tmp_path / "trace.mcap"
    _spool(spool_path(trace), 10, end=True)
    with pytest.raises(RigError, match=r"trace\.journal is missing"):
        rebuild(trace)
