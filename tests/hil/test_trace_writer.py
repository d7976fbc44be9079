"""The trace writer's two ways of building a block's records (the C library,
firmware_c/tools/mcap_block.c, and numpy where it is not built), with and without its
thread for the chunks: the same file, byte for byte, which the readers read."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import hil.recorder.writer as recorder_writer
from hil import sil
from hil.recorder import RunRecorder
from hil.recorder.writer import rows_of
from hil.scenario import load_scenario
from hil.trace import mcapwrite
from hil.trace.format import LOG_TOPIC, TRUTH_TOPIC, frames_topic
from hil.trace.verify import verify

ROOT = Path(__file__).resolve().parents[2]
ORIGIN_NS = 1_765_000_000_000_000_000


def _trace(path: Path, res: sil.SilResult, scn: sil.Scenario) -> None:
    """A SIL run's trace as run_sil writes it, with a long log line among the ticks (a
    record larger than a chunk's room)."""
    rec = RunRecorder(path, bus="sil", node_id=scn.node_id, period_s=scn.period_s,
                      metadata={"scenario": scn.name}, origin_ns=ORIGIN_NS,
                      attachments={}, keep_telemetry=False)
    rec.log(0.0, "info", "start")
    rec.log(0.05, "info", "x" * 200_000)
    for tick, kind, label in res.fired:
        rec.event(tick * scn.period_s, kind, label)
    tr = res.record()
    for a, b, frames in sil.synth_frame_blocks(scn, res, ORIGIN_NS):
        rec.write_block(frames, rows_of(tr, a, b))
    rec.log(scn.duration_s, "info", "end")
    rec.finish()


@pytest.fixture(scope="module")
def run() -> tuple[sil.Scenario, sil.SilResult]:
    scn = load_scenario(ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml")
    res = sil.simulate(scn)
    res.cols[sil.EXEC_US][:] = 12.5  # measured time: not the same in two runs
    return scn, res


def test_library_and_numpy_write_the_same_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        run: tuple[sil.Scenario, sil.SilResult]) -> None:
    if mcapwrite.native_library() is None:
        pytest.skip("the trace writer's library is not built (make firmware)")
    scn, res = run
    monkeypatch.setattr(time, "time_ns", lambda: ORIGIN_NS)  # the attachments' times
    # small chunks: blocks cut across many of them, records that need a larger buffer
    monkeypatch.setattr(recorder_writer, "CHUNK_SIZE", 64 * 1024)
    files = {}
    for name, native, threaded in (("c", True, True), ("c-one-thread", True, False),
                                   ("numpy", False, True)):
        monkeypatch.setattr(recorder_writer, "McapBlockWriter", lambda *a, n=native, t=threaded,
                            **k: mcapwrite.McapBlockWriter(*a, **k, native=n, threaded=t))
        _trace(tmp_path / f"{name}.mcap", res, scn)
        files[name] = (tmp_path / f"{name}.mcap").read_bytes()
    assert files["c"] == files["c-one-thread"] == files["numpy"]

    path = tmp_path / "c.mcap"
    assert verify(path).ok
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and len(summary.chunk_indexes) > 100
        topics = [ch.topic for _, ch, _ in reader.iter_messages()]
    assert topics.count(TRUTH_TOPIC) == res.n_ticks
    assert topics.count(frames_topic("sil")) > 4 * res.n_ticks
    assert topics.count(LOG_TOPIC) == 3


def test_a_part_whose_places_go_back_is_refused() -> None:
    import io

    w = mcapwrite.McapBlockWriter(io.BytesIO(), library="t", chunk_size=4096, zstd_level=1)
    sid = w.register_schema("s", "jsonschema", b"{}")
    ch = w.register_channel("/t", "json", sid)
    rec = mcapwrite.MSG_HEADER.pack(5, 22 + 2, ch, 0, 10, 10) + b"{}"
    part = mcapwrite.SerializedPart(rec * 2, np.array([1.0, 0.5]), np.array([ch, ch]),
                                    np.array([10, 10]), np.array([len(rec)] * 2))
    with pytest.raises(ValueError, match="places decrease"):
        w.add_parts([part])
    w.close()
