"""hil trace info, plot, export and diff on small synthetic traces."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from hil.cli import main
from hil.trace import format as fmt
from hil.trace.diff import DEFAULT_TOLERANCES, diff
from hil.trace.export import write_csv
from hil.trace.model import open_trace
from tests.hil.trace_synth import make_run

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    a = make_run(tmp_path_factory.mktemp("a"))
    same = make_run(tmp_path_factory.mktemp("same"))
    other = make_run(tmp_path_factory.mktemp("other"), gain=1.05)
    return a, same, other


def test_info_lists_channels_counts_metadata_verdicts(runs: tuple[Path, Path, Path],
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    assert main(["trace", "info", str(runs[0])]) == 0
    out = capsys.readouterr().out
    for s in ("/plant/truth", "forcehil/PlantTruth", "200", "rate /s", "metadata forcehil:",
              "period_s = 0.001", "step.toml (application/toml", "forcehil.dbc",
              "steady_state", "PASS", "duration 0.2 s", "from the plant/host side"):
        assert s in out, s


def test_plot_writes_a_png(runs: tuple[Path, Path, Path], tmp_path: Path) -> None:
    out = tmp_path / "p.png"
    assert main(["trace", "plot", str(runs[0]), "force_true_n", "force_hat_n",
                 "/can/vcan9/decoded/STATUS.heartbeat", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["trace", "plot", str(runs[0]), "no_such_signal", "--out", str(out)]) == 2


def test_export_flattens_nested_fields(runs: tuple[Path, Path, Path], tmp_path: Path) -> None:
    trace = open_trace(runs[0])
    buf = io.StringIO()
    n = write_csv(trace, "/can/vcan9/frames", buf)
    rows = list(csv.DictReader(io.StringIO(buf.getvalue())))
    assert n == len(rows) == trace.count("/can/vcan9/frames")
    assert list(rows[0])[:4] == ["log_time_s", "header.stamp.sec", "header.stamp.nsec",
                                 "header.frame_id"]
    assert rows[0]["id"] == "17" and rows[0]["data.0"] == "1" and "data.7" in rows[0]
    out = tmp_path / "truth.csv"
    assert main(["trace", "export", str(runs[0]), "--topic", "/plant/truth", "--csv",
                 "--out", str(out)]) == 0
    truth = list(csv.DictReader(out.open()))
    first = trace.records("/plant/truth")[5].data
    assert float(truth[5]["force_true_n"]) == first["force_true_n"]  # exact round trip
    assert main(["trace", "export", str(runs[0]), "--topic", "/nope", "--csv"]) == 2


def test_diff_same_run_is_zero_and_a_changed_run_is_outside(runs: tuple[Path, Path, Path],
                                                           ) -> None:
    a, same, other = runs
    rows = diff(open_trace(a), open_trace(same), {})
    assert {r.signal for r in rows} >= {"force_true_n", "force_hat_n", "pos_m"}
    assert all(r.max_abs == 0 and r.ok for r in rows)
    assert main(["trace", "diff", str(a), str(same)]) == 0
    rows = {r.signal: r for r in diff(open_trace(a), open_trace(other), {})}
    assert not rows["force_true_n"].ok and rows["force_true_n"].max_abs == pytest.approx(
        0.005, rel=0.05)
    assert rows["force_true_n"].tol == DEFAULT_TOLERANCES["force_true_n"]
    assert main(["trace", "diff", str(a), str(other)]) == 1
    args = ["trace", "diff", str(a), str(other)]
    for s in ("force_true_n", "force_hat_n", "dist_hat_n", "pos_m", "enc_pos_m", "current_a",
              "i_ref_a"):
        args += ["--tol", f"{s}=0.1"]
    assert main(args) == 0
    assert main(["trace", "diff", str(a), str(other), "--tol", "bogus"]) == 2
    assert main(["trace", "diff", str(a), str(other), "--tol", "nosuch=1"]) == 2


def test_the_foxglove_layout_names_real_topics_and_fields(runs: tuple[Path, Path, Path]
                                                          ) -> None:
    layout = json.loads((ROOT / "foxglove" / "forcehil-layout.json").read_text())
    trace = open_trace(runs[0])
    cfg = layout["configById"]
    paths = [p["value"] for c in cfg.values() for p in c.get("paths", [])]
    for want in ("force_cmd_n", "force_true_n", "force_hat_n", "pos_m", "current_a"):
        assert any(p.endswith("." + want) for p in paths), want
    for p in paths:
        topic, _, field = p.rpartition(".")
        if topic == fmt.TRUTH_TOPIC and field in fmt.TRUTH_OPTIONAL:
            continue  # the synthetic runs here have no drive state; the real loops do
        assert field in trace.records_head(topic), p
    assert cfg["RosOut!log"]["topicToRender"] == fmt.LOG_TOPIC
    assert cfg["RawMessages!events"]["topicPath"] == fmt.EVENTS_TOPIC
    # the verdicts, the frames and the drive state have panels of their own
    assert cfg["Table!verdicts"]["topicPath"] == fmt.VERDICTS_TOPIC
    assert cfg["RawMessages!frames"]["topicPath"] == fmt.frames_topic("vcan0")
    assert [p["value"] for p in cfg["StateTransitions!drive"]["paths"]] == [
        f"{fmt.TRUTH_TOPIC}.drive_state"]
    assert "drive_state" in fmt.TRUTH_OPTIONAL

    def panels(node: object) -> list[str]:
        if isinstance(node, str):
            return [node]
        assert isinstance(node, dict)
        return panels(node["first"]) + panels(node["second"])
    assert sorted(panels(layout["layout"])) == sorted(cfg)
