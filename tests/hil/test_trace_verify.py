"""hil trace verify: a good trace passes; damage, miscounts and bad messages are named."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.writer import Writer

from hil.cli import main
from hil.trace.errors import TraceUnreadableError
from hil.trace.verify import verify
from tests.hil.trace_synth import make_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("run")
    make_run(folder)
    return folder


def test_a_good_trace_verifies(run_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rep = verify(run_dir / "trace.mcap")
    assert rep.ok, rep.problems
    assert main(["trace", "verify", str(run_dir / "trace.mcap")]) == 0
    assert "OK" in capsys.readouterr().out


def test_a_flipped_byte_in_a_chunk_fails_its_crc(run_dir: Path, tmp_path: Path) -> None:
    data = bytearray((run_dir / "trace.mcap").read_bytes())
    i = data.index(b"\x06", 200)  # a chunk record after the header/metadata/attachments
    data[i + 200] ^= 0xFF
    bad = tmp_path / "trace.mcap"
    bad.write_bytes(bytes(data))
    rep = verify(bad)
    assert not rep.ok
    assert main(["trace", "verify", str(bad)]) == 1


def test_a_truncated_trace_is_a_problem_not_a_crash(run_dir: Path, tmp_path: Path) -> None:
    data = (run_dir / "trace.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    rep = verify(cut)
    assert not rep.ok
    assert any("cut short" in p for p in rep.problems)


def test_not_an_mcap_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "notes.mcap"
    f.write_text("hello")
    with pytest.raises(TraceUnreadableError):
        verify(f)
    assert main(["trace", "verify", str(f)]) == 2
    assert "notes.mcap" in capsys.readouterr().err
    assert main(["trace", "verify", str(tmp_path / "missing.mcap")]) == 2


def test_frame_counts_are_checked_against_summary_json(run_dir: Path, tmp_path: Path) -> None:
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "trace.mcap").write_bytes((run_dir / "trace.mcap").read_bytes())
    summ = json.loads((run_dir / "summary.json").read_text())
    summ["metrics"]["frames_rx"] += 3
    summ["trace"] = str(folder / "trace.mcap")
    (folder / "summary.json").write_text(json.dumps(summ))
    rep = verify(folder / "trace.mcap")
    assert any("metrics.frames_rx" in p for p in rep.problems), rep.problems


def test_sensor_gaps_agree_with_the_drives_missing_counter(tmp_path: Path) -> None:
    # the synthetic drive counts the dropped SENSOR ticks, as the firmware does
    make_run(tmp_path, drop_sensor_ticks=(30, 31, 77))
    rep = verify(tmp_path / "trace.mcap")
    assert rep.ok, rep.problems


def test_frames_that_end_before_the_truth_are_missing(tmp_path: Path) -> None:
    # a listener that died: /plant/truth runs on, the SENSOR frames stop (issue 11, item 5)
    make_run(tmp_path, drop_sensor_ticks=tuple(range(150, 200)))
    rep = verify(tmp_path / "trace.mcap")
    assert any("its last 50 ticks (150-199" in p for p in rep.problems), rep.problems


def test_messages_are_checked_against_their_schema(tmp_path: Path) -> None:
    f = tmp_path / "bad.mcap"
    with f.open("wb") as out:
        w = Writer(out)
        w.start()
        sid = w.register_schema("t", "jsonschema", json.dumps(
            {"type": "object", "properties": {"x": {"type": "number"}},
             "required": ["x"]}).encode())
        ch = w.register_channel("/t", "json", sid)
        w.add_message(ch, 1, b'{"x": 1.5}', 1, 0)
        w.add_message(ch, 2, b'{"x": "no"}', 2, 1)
        w.add_message(ch, 1, b'{"y": 1}', 3, 2)  # also goes back in time
        w.add_message(ch, 3, b'not json', 3, 3)
        w.finish()
    rep = verify(f)
    text = "\n".join(rep.problems)
    assert "/t: message 1" in text and "'no' is not of type 'number'" in text
    assert "'x' is a required property" in text
    assert "log time goes back" in text
    assert "is not JSON" in text


def _listened_trace(path: Path, *, drops: int = 0, loop_rx_extra: int = 0,
                    fault: bool = False) -> Path:
    """A trace as a run with the bus listener writes it: frames with their receive times,
    the listener's figures (forcehil.bus) and the loop's counters (forcehil.loop)."""
    from hil.recorder import BusTimeline, RunRecorder
    from plant_emulator.lockstep import TickRecord
    from protocols import frame_id
    from protocols.codec import MessageCodec

    rr = RunRecorder(path, bus="vcan0", node_id=1, period_s=1e-4,
                     metadata={"scenario": "x", "node_id": "1", "period_s": "0.0001",
                               "channel": "vcan0"}, attachments={})
    bt = BusTimeline(rr, 1)
    bt.window = [0, 10**12]
    sensor, act = MessageCodec("SENSOR"), MessageCodec("ACTUATION")
    rec = TickRecord()
    recs = []
    for k in range(50):
        rec.append_at_rest(k, 1000 + k * 1000)
        recs.append((1010 + k * 1000, frame_id("SENSOR", 1),
                     sensor.encode({"tick": k, "pos_m": 0.0})))
        recs.append((1020 + k * 1000, frame_id("ACTUATION", 1),
                     act.encode({"tick": k, "i_ref_a": 0.0, "state": 2})))
    bt.add_truth(rec)
    bt.frames.extend(recs)
    if fault:
        rr.event(0.001, "drop", "drop SENSOR")
    bt.flush(final=True)
    rr.bus = bt.summary(drops, len(recs))
    rr.loop = {"ticks": 50, "frames_tx": 50, "frames_rx": 50 + loop_rx_extra,
               "stale_actuations": 0}
    rr.finish()
    return path


def test_listened_frames_are_checked_against_the_loop_and_the_kernel(tmp_path: Path) -> None:
    good = verify(_listened_trace(tmp_path / "good.mcap"))
    assert good.ok, good.problems
    assert any("while the loop counted: 50 from the plant/host side, 50 from the drive" in n
               for n in good.notes), good.notes
    off = verify(_listened_trace(tmp_path / "off.mcap", loop_rx_extra=1))
    assert any("the loop counted frames_rx = 51" in p for p in off.problems), off.problems
    dropped = verify(_listened_trace(tmp_path / "drop.mcap", drops=3))
    assert any("dropped 3 frame(s)" in p for p in dropped.problems), dropped.problems
    faulty = verify(_listened_trace(tmp_path / "fault.mcap", loop_rx_extra=1, fault=True))
    assert faulty.ok, faulty.problems  # bus faults: the counters are not held to the frames
    assert any("injected bus faults (drop)" in n for n in faulty.notes), faulty.notes
