"""hil trace recover: a trace cut anywhere (kill -9 mid-chunk) gives a finished MCAP that
verifies and holds every complete message before the cut."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.cli import main
from hil.trace.errors import TraceError
from hil.trace.mcapfile import scan_mcap
from hil.trace.model import open_trace
from hil.trace.recover import recover
from hil.trace.verify import verify
from tests.hil.trace_synth import make_run


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # small chunks, so that cuts fall before, inside and between many of them
    return make_run(tmp_path_factory.mktemp("run"), chunk_size=8 * 1024, summary=False)


def test_cuts_at_many_offsets_recover_and_verify(trace: Path, tmp_path: Path) -> None:
    data = trace.read_bytes()
    full = scan_mcap(trace)
    assert full.finished and len(full.chunks) > 5
    first_chunk = full.chunks[0].offset
    last = -1
    for frac in (0.2, 0.35, 0.5, 0.63, 0.8, 0.97):
        cut = int(len(data) * frac)
        src = tmp_path / f"cut{cut}.mcap"
        src.write_bytes(data[:cut])
        assert verify(src).ok is False  # cut: verify says so
        out = tmp_path / f"rec{cut}.mcap"
        r = recover(src, out)
        rep = verify(out)
        assert rep.ok, (cut, rep.problems)
        # every message of every complete chunk before the cut is there
        complete = sum(c.n_messages for c in full.chunks
                       if c.offset + 1 < cut and _chunk_end(data, c.offset) <= cut)
        assert r.total >= complete
        assert r.total > last  # a later cut never recovers less
        last = r.total
        if cut > first_chunk + 20_000:
            assert r.messages["/plant/truth"] > 0
        # same schemas, channels, metadata and attachments
        rec = open_trace(out)
        assert [c.topic for c in rec.scan.channels.values()] == \
            [c.topic for c in full.channels.values()]
        assert rec.metadata["forcehil"] == {m.name: m.metadata
                                            for m in full.metadata}["forcehil"]
        assert [a.name for a in rec.scan.attachments] == [a.name for a in full.attachments]
        # message data and times are copied as they were
        orig = {(m.channel_id, m.sequence): m for m in full.messages}
        for m in rec.scan.messages[::50]:
            o = orig[(m.channel_id, m.sequence)]
            assert (o.log_time, o.publish_time, o.data) == (m.log_time, m.publish_time, m.data)


def _chunk_end(data: bytes, offset: int) -> int:
    return offset + 9 + int.from_bytes(data[offset + 1:offset + 9], "little")


def test_a_finished_trace_recovers_whole(trace: Path, tmp_path: Path) -> None:
    r = recover(trace, tmp_path / "copy.mcap")
    assert r.was_finished and r.total == len(scan_mcap(trace).messages)
    assert r.messages["/hil/verdicts"] == 4


def test_cli_reports_what_was_recovered(trace: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "trace.mcap"
    src.write_bytes(trace.read_bytes()[: trace.stat().st_size * 2 // 3])
    assert main(["trace", "recover", str(src)]) == 0
    out = capsys.readouterr().out
    assert "recovered" in out and "/plant/truth" in out and "last at" in out
    rec = tmp_path / "trace.recovered.mcap"
    assert main(["trace", "verify", str(rec)]) == 0
    assert main(["trace", "info", str(rec)]) == 0


def test_nothing_to_recover_is_an_error(trace: Path, tmp_path: Path) -> None:
    src = tmp_path / "tiny.mcap"
    src.write_bytes(trace.read_bytes()[:30])
    with pytest.raises(TraceError, match="nothing to recover"):
        recover(src)
    assert main(["trace", "recover", str(src)]) == 2
