"""MCAP as a python-can log format: can.Logger / can.LogReader by the .mcap suffix."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import pytest

from hil.trace.canlog import McapReader, McapWriter
from hil.trace.model import open_trace
from hil.trace.verify import verify
from tests.hil.trace_synth import make_run


def test_the_entry_points_register_mcap() -> None:
    from importlib.metadata import entry_points
    w = {e.name: e.value for e in entry_points(group="can.io.message_writer")}
    r = {e.name: e.value for e in entry_points(group="can.io.message_reader")}
    assert w.get(".mcap") == "hil.trace.canlog:McapWriter"
    assert r.get(".mcap") == "hil.trace.canlog:McapReader"


def test_logger_and_logreader_round_trip(tmp_path: Path) -> None:
    f = tmp_path / "bus.mcap"
    sent = [can.Message(timestamp=1700000000.0 + i * 1e-3, arbitration_id=0x100 + i,
                        data=bytes([i] * (i % 9)), is_rx=i % 2 == 0, channel="vcan0",
                        is_extended_id=False) for i in range(20)]
    sent.append(can.Message(timestamp=1700000001.0, arbitration_id=0x1ABCDEF, data=bytes(12),
                            is_fd=True, bitrate_switch=True, channel="can1"))
    logger = can.Logger(f)
    assert isinstance(logger, McapWriter)
    with logger:
        for m in sent:
            logger(m)
    reader = can.LogReader(f)
    assert isinstance(reader, McapReader)
    got = list(reader)
    assert len(got) == len(sent)
    for a, b in zip(sent, got, strict=True):
        assert a.equals(b, timestamp_delta=1e-6), (a, b)
    assert verify(f).ok
    assert sorted(open_trace(f).topics) == ["/can/can1/frames", "/can/vcan0/frames"]


def test_reading_a_run_trace_yields_its_frames(tmp_path: Path) -> None:
    trace = make_run(tmp_path)
    msgs = list(can.LogReader(trace))
    assert len(msgs) == open_trace(trace).count("/can/vcan9/frames")
    sensor = [m for m in msgs if m.arbitration_id == 0x021]
    assert sensor and not any(m.is_rx for m in sensor)  # the plant sent them
    assert all(m.is_rx for m in msgs if m.arbitration_id == 0x031)
    # Unix time (the run's start on the wall clock + virtual time), a float: to about 1 us
    start = open_trace(trace).origin_ns / 1e9
    assert msgs[0].channel == "vcan9"
    assert sensor[3].timestamp - start == pytest.approx(3e-3, abs=1e-6)
    # the command line of the brief
    out = subprocess.run([sys.executable, "-c", "import can, sys; r = can.LogReader(sys.argv[1]);"
                          " print(sum(1 for _ in r))", str(trace)],
                         capture_output=True, text=True, check=True).stdout
    assert int(out) == len(msgs)


def test_can_player_replays_a_trace(tmp_path: Path) -> None:
    trace = make_run(tmp_path)
    r = subprocess.run([sys.executable, "-m", "can.player", "-i", "virtual", "-c", "t",
                        "--ignore-timestamps", str(trace)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr


def test_append_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="appended"):
        McapWriter(tmp_path / "x.mcap", append=True)


def _schemas_in_data_and_summary(path: Path) -> tuple[set[int], set[int]]:
    from mcap.reader import make_reader
    from mcap.records import Schema
    from mcap.stream_reader import StreamReader

    with path.open("rb") as f:
        data = {r.id for r in StreamReader(f, skip_magic=False).records
                if isinstance(r, Schema)}
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    return data, set() if summary is None else set(summary.schemas)


@pytest.mark.parametrize("n_frames", [0, 3])
def test_logger_file_names_only_schemas_its_data_holds(tmp_path: Path, n_frames: int) -> None:
    f = tmp_path / "bus.mcap"
    w = can.Logger(str(f))
    for i in range(n_frames):
        w.on_message_received(can.Message(timestamp=1.0 + i, arbitration_id=0x10 + i,
                                          data=b"\x01", channel="vcan0"))
    w.stop()
    data, summary = _schemas_in_data_and_summary(f)
    assert summary <= data
    assert len(summary) == (1 if n_frames else 0)
    assert len(list(can.LogReader(str(f)))) == n_frames
