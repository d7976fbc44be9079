"""Runs of any length: a SIL run's per-tick columns in files, worked on a chunk at a time,
give the numbers of the whole run in memory, and its memory does not grow with its length."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from bench import run_memory
from hil import columns, sil
from hil.cli import main as hil_main
from hil.scenario import load_scenario
from hil.signals import Series
from hil.specs import extreme, step_time

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.2.toml"
CHUNK = 3001  # small and odd: chunks end inside telemetry and STATUS periods


def test_chunked_columns_give_the_whole_runs_measurements(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    scn = load_scenario(TABLE1, {"firmware.telemetry_decimation": 4})
    whole = sil.simulate(scn)
    want = [m.to_dict() for m in sil.measure(scn, whole, None)]
    monkeypatch.setattr(columns, "CHUNK_TICKS", CHUNK)
    cols = columns.Columns(tmp_path / "cols")
    res = sil.simulate(scn, cols)
    assert isinstance(res.cols, np.memmap)
    same = [c for c in range(sil.NCOLS) if c != sil.EXEC_US]  # the core's own step time varies
    assert np.array_equal(res.cols[same], whole.cols[same])
    got = [m.to_dict() for m in sil.measure(scn, res, None, cols)]
    assert got == want and any(m["value"] is not None for m in got)
    cols.remove()
    assert not (tmp_path / "cols").exists()
    assert float(res.cols[sil.FTRUE, -1]) == float(whole.cols[sil.FTRUE, -1])  # still mapped


def test_frames_made_a_chunk_at_a_time_are_those_of_the_whole_run(
        monkeypatch: pytest.MonkeyPatch) -> None:
    scn = load_scenario(TABLE1, {"firmware.telemetry_decimation": 3,
                                 "firmware.status_decimation": 7})
    res = sil.simulate(scn)
    monkeypatch.setattr(columns, "TRACE_CHUNK_TICKS", res.n_ticks)
    assert len(list(sil.synth_frame_blocks(scn, res, 10**18))) == 1
    whole = sil.synth_frames(scn, res, 10**18)
    monkeypatch.setattr(columns, "TRACE_CHUNK_TICKS", CHUNK)
    blocks = list(sil.synth_frame_blocks(scn, res, 10**18))
    assert len(blocks) == -(-res.n_ticks // CHUNK)
    assert [(a, b) for a, b, _ in blocks][-1][1] == res.n_ticks
    joined = sil.synth_frames(scn, res, 10**18)
    for f in dataclasses.fields(whole):
        assert np.array_equal(getattr(joined, f.name), getattr(whole, f.name)), f.name


def test_a_trace_written_a_chunk_at_a_time_verifies(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(columns, "CHUNK_TICKS", CHUNK)
    monkeypatch.setattr(columns, "TRACE_CHUNK_TICKS", CHUNK)
    monkeypatch.setattr(columns, "IN_MEMORY_TICKS", 0)  # its columns in files
    made: list[Path] = []
    remove = columns.Columns.remove

    def seen_then_removed(self: columns.Columns) -> None:
        made.extend(self.folder.iterdir() if self.folder else [])
        remove(self)

    monkeypatch.setattr(columns.Columns, "remove", seen_then_removed)
    scn = load_scenario(TABLE1)
    out = sil.run_sil(scn, tmp_path / "run").outcome
    assert len(made) > 10 and all(f.suffix == ".npy" for f in made)
    assert out.verdict == "PASS"
    assert not (tmp_path / "run" / sil.COLUMNS_DIR).exists()
    m = json.loads((tmp_path / "run" / "summary.json").read_text())["metrics"]
    assert m["ticks"] == scn.n_ticks and m["frames_tx"] > scn.n_ticks
    assert hil_main(["trace", "verify", str(tmp_path / "run" / "trace.mcap")]) == 0
    assert "OK" in capsys.readouterr().out


@pytest.mark.parametrize("ordered", [True, False])
def test_a_window_of_an_ordered_series_is_the_masks_window(ordered: bool) -> None:
    rng = np.random.default_rng(1)
    t = np.arange(5000) * 1e-4
    if not ordered:
        t = rng.permutation(t)
    s = Series(t, rng.normal(size=len(t)), ordered)
    for a, b in [*rng.uniform(-0.1, 0.6, size=(200, 2)).tolist(), (0.1, 0.1), (0.2, 0.1)]:
        m = (t >= a - 1e-12) & (t <= b + 1e-12)
        assert np.array_equal(s.window(a, b), s.values[m])


def test_an_hour_of_sil_runs_in_bounded_memory() -> None:
    """One hour of simulated time (36 M ticks) through run_sil without trace, in a child:
    its peak anonymous memory within the stated bound and about that of a 10 s run."""
    short = run_memory.peak(10.0)
    hour = run_memory.peak(3600.0)
    assert short["verdict"] == hour["verdict"] == "PASS"
    assert hour["rss_anon_peak_mb"] <= sil.RUN_ANON_MEMORY_MB, hour
    # the columns alone would be 36 M x 14 x 8 B = 4 GB in memory
    assert hour["rss_anon_peak_mb"] < short["rss_anon_peak_mb"] + 100, (short, hour)


@pytest.mark.parametrize("kind", ["settling_time", "rise_time", "peak_time"])
def test_step_times_a_chunk_at_a_time_are_the_whole_series(
        kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    t = np.arange(20000) * 1e-4
    y = 1.0 - np.exp(-t / 0.01) * np.cos(t * 300.0)
    y[7000] = y[9000] = y.max()  # a tie: the first one counts
    if kind == "settling_time":  # the whole-array forms, as the oracle
        want = float(t[np.nonzero(np.abs(y - 1.0) > 0.02)[0][-1] + 1])
    elif kind == "rise_time":
        want = float(t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)])
    else:
        want = float(t[np.argmax(y)])
    monkeypatch.setattr(columns, "CHUNK_TICKS", CHUNK)
    assert step_time(kind, t, y, 1.0, 0.0, 2.0) == want
    assert extreme(y, True) == float(np.max(y)) and extreme(y, False) == float(np.min(y))
    y[12345] = np.nan
    assert math.isnan(extreme(y, True))


@pytest.mark.parametrize("keep", [True, False])
def test_a_recorder_that_keeps_no_telemetry_still_writes_it(tmp_path: Path, keep: bool) -> None:
    from hil.recorder import RunRecorder

    scn = load_scenario(TABLE1)
    res = sil.simulate(scn)
    rec = RunRecorder(tmp_path / "t.mcap", bus="sil", node_id=scn.node_id,
                      period_s=scn.period_s, metadata={}, attachments={},
                      origin_ns=10**18, keep_telemetry=keep)
    rec.write_block(sil.synth_frames(scn, res, 10**18), res.record())
    out = rec.finish()
    assert out.counts["/drive/telemetry"] == res.n_ticks
    assert len(out.telemetry) == (res.n_ticks if keep else 0)
