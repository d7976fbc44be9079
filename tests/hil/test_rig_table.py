"""A rig in layers: the command line over a rig file (--rig FILE) over the scenario's [rig]
over python-can's configuration; bad tables refused naming the file and key; a bus a run
cannot take yet refused before anything starts. No CAN needed."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hil.cli.common import add_bus_args, rig_argv, rig_of, run_target
from hil.errors import ScenarioError
from hil.outcome import RunOutcome
from hil.rig import (
    EXIT_BUS_OPEN,
    EXIT_NO_DRIVE,
    EXIT_WRONG_BOARD,
    BusOpenError,
    NoDriveError,
    WrongBoardError,
    load_rig_file,
    parse_rig_table,
)
from hil.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
pytest_plugins = ["pytester"]


@pytest.fixture
def no_can_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """python-can's configuration empty: a HOME of our own, no CAN_* variables."""
    monkeypatch.setenv("HOME", str(tmp_path))
    for k in [k for k in os.environ if k.startswith("CAN_")]:
        monkeypatch.delenv(k)
    return tmp_path


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    p.add_argument("--mode", default="lockstep")
    add_bus_args(p)
    return p.parse_args(list(argv))


def _scenario(tmp_path: Path, rig: str, scenario_extra: str = "") -> Path:
    f = tmp_path / "with_rig.toml"
    base = SCENARIO.parent / "base.toml"
    f.write_text(f'[scenario]\nbase = "{base}"\nname = "with_rig"\n{scenario_extra}\n'
                 f"[rig]\n{rig}\n")
    return f


def test_rig_file_keys_are_checked():
    got = parse_rig_table("r.toml", {"interface": "pcan", "channel": "PCAN_USBBUS1",
                                     "bitrate": 500000, "fd": True, "data_bitrate": 2000000,
                                     "bus_kwargs": {"receive_own_messages": False},
                                     "node_id": 4, "drive": "external", "board_id": 0x46480001})
    assert got["board_id"] == 0x46480001 and got["bus_kwargs"] == {"receive_own_messages": False}


@pytest.mark.parametrize(("table", "words"), [
    ({"bitrat": 500000}, "r.toml: rig.bitrat: unknown key (known: bitrate, board_id"),
    ({"bitrate": "500k"}, "r.toml: rig.bitrate: must be an integer (bit/s), got str '500k'"),
    ({"bitrate": True}, "r.toml: rig.bitrate: must be an integer (bit/s), got bool"),
    ({"fd": 1}, "r.toml: rig.fd: must be true or false, got int 1"),
    ({"node_id": 16}, "r.toml: rig.node_id: must be an integer in [1, 15], got 16"),
    ({"drive": "remote"}, "r.toml: rig.drive: must be one of spawn, external, got 'remote'"),
    ({"board_id": "0x46480001"}, "r.toml: rig.board_id: must be an integer (TOML takes hex"),
    ({"bus_kwargs": "x=1"}, "r.toml: rig.bus_kwargs: must be a table"),
])
def test_a_bad_rig_key_names_the_file_and_key(table, words):
    with pytest.raises(ScenarioError) as e:
        parse_rig_table("r.toml", table)
    assert str(e.value).startswith(words), str(e.value)


def test_a_rig_file_holds_one_rig_table(tmp_path):
    f = tmp_path / "bench.toml"
    f.write_text("[rig]\nchannel = 'vcan2'\n[plant]\nmass_kg = 1\n")
    with pytest.raises(ScenarioError, match=r"bench\.toml: plant: unknown key \(a rig file"):
        load_rig_file(f)
    f.write_text("channel = 'vcan2'\n")
    with pytest.raises(ScenarioError, match=r"bench\.toml: channel: unknown key"):
        load_rig_file(f)
    f.write_text("[rig\n")
    with pytest.raises(ScenarioError, match=r"bench\.toml: not valid TOML"):
        load_rig_file(f)
    with pytest.raises(ScenarioError, match=r"nope\.toml: cannot read"):
        load_rig_file(tmp_path / "nope.toml")


def test_command_line_over_rig_file_over_scenario_over_python_can(no_can_config, tmp_path):
    (no_can_config / ".canrc").write_text("[default]\ninterface = socketcan\n"
                                          "channel = vcan3\nbitrate = 250000\n")
    rig_file = tmp_path / "bench.toml"
    rig_file.write_text("[rig]\nchannel = 'vcan2'\nnode_id = 5\n"
                        "bus_kwargs = { a = 1, b = 2 }\n")
    scn = load_scenario(_scenario(tmp_path, "channel = 'vcan1'\nnode_id = 6\n"
                                  "drive = 'external'\nboard_id = 7\n"
                                  "bus_kwargs = { b = 20, c = 30 }\n"))
    assert scn.node_id == 6  # the scenario's [rig] gives the scenario its node id

    def target(*argv: str) -> tuple[str, int | None, str, int | None]:
        t = run_target(_args(*argv), scn)
        return t.channel, t.node_id, t.drive, t.expect_board_id

    assert run_target(_args()).channel == "vcan3"  # python-can's configuration alone
    assert target() == ("vcan1", 6, "external", 7)  # the scenario's [rig] over it
    assert target("--rig", str(rig_file)) == ("vcan2", 5, "external", 7)  # the rig file over
    assert target("--rig", str(rig_file), "-c", "vcan0", "--node-id", "3",  # the options over
                  "--board-id", "0x46480001") == ("vcan0", 3, "external", 0x46480001)
    from hil.cli.common import rig_of
    rig = rig_of(_args("--rig", str(rig_file), "--bus-kwargs", "a=9"), scn)
    assert rig.bus.kwargs == {"a": 9, "b": 2, "c": 30}  # by name, the higher layer's
    assert rig.bus.resolved()["bitrate"] == 250000  # what no layer gives: python-can's
    assert rig.origin["channel"] == str(rig_file) and rig.origin["drive"] == str(scn.path)


def test_no_bus_anywhere_is_the_harness_own_vcan0(no_can_config):
    assert run_target(_args()).channel == "vcan0"
    assert run_target(_args("-c", "vcan2")).channel == "vcan2"  # -c alone: SocketCAN
    assert run_target(_args("-i", "socketcan", "-c", "vcan1")).channel == "vcan1"
    assert run_target(_args("-c", "vcan1")).drive == "spawn"


@pytest.mark.parametrize("canrc", [None, "[default]\ninterface = slcan\nchannel = /dev/ttyX\n"])
def test_a_bus_off_socketcan_goes_to_the_run_as_python_can_bus(no_can_config, canrc):
    if canrc is None:
        args = _args("-i", "virtual", "-c", "rig0", "--drive", "external")
        want = ("virtual", "rig0")
    else:
        (no_can_config / ".canrc").write_text(canrc)
        args = _args("--drive", "external")
        want = ("slcan", "/dev/ttyX")
    t = run_target(args)
    assert t.bus is not None and t.channel == want[1]
    assert (t.bus.resolved()["interface"], str(t.bus.resolved()["channel"])) == want
    assert run_target(_args("-i", "socketcan", "-c", "vcan1")).bus is None  # the fast paths
    assert run_target(args, mode="sil").mode == "sil"  # no bus in SIL
    with pytest.raises(BusOpenError, match=r"a sweep runs on SocketCAN only") as e:
        rig_of(args).run_channel("a sweep")
    assert e.value.exit_code == EXIT_BUS_OPEN


def test_board_id_only_for_an_external_drive(no_can_config, tmp_path):
    with pytest.raises(ScenarioError, match=r"command line: board_id: only for an external"):
        run_target(_args("--board-id", "0x46480001"))
    with pytest.raises(SystemExit):  # argparse: not a number
        _args("--board-id", "board7")
    f = tmp_path / "bench.toml"
    f.write_text("[rig]\nboard_id = 0x46480001\n")
    with pytest.raises(ScenarioError, match=r"bench\.toml: board_id: only for an external"):
        run_target(_args("--rig", str(f)))
    assert run_target(_args("--rig", str(f), "--drive", "external")).expect_board_id == \
        0x46480001


def test_a_scenario_rig_table_is_checked(tmp_path):
    with pytest.raises(ScenarioError, match=r"with_rig\.toml: rig\.bitrate: must be an int"):
        load_scenario(_scenario(tmp_path, "bitrate = 5e5"))
    with pytest.raises(ScenarioError, match=r"with_rig\.toml: rig\.node_id: 4 differs from "
                       r"scenario\.node_id = 3"):
        load_scenario(_scenario(tmp_path, "node_id = 4", "node_id = 3"))
    assert load_scenario(_scenario(tmp_path, "node_id = 4", "node_id = 4")).node_id == 4
    assert load_scenario(SCENARIO).rig == {}


def test_node_id_from_the_command_line_is_range_checked(no_can_config):
    with pytest.raises(ScenarioError, match=r"--node-id: node_id: must be an integer in "
                       r"\[1, 15\], got 99"):
        run_target(_args("--node-id", "99"))


def test_start_up_failures_have_their_own_exit_codes():
    assert (NoDriveError("x").exit_code, WrongBoardError("x").exit_code) == (
        EXIT_NO_DRIVE, EXIT_WRONG_BOARD) == (31, 32)
    assert str(NoDriveError("no drive answers at node id 7")).startswith("drive: no drive")
    o = RunOutcome("s", Path("."), "ERROR", summary={"error_exit_code": 32})
    assert o.exit_code == 32
    assert RunOutcome("s", Path("."), "ERROR", summary={"error_exit_code": None}).exit_code == 2
    assert RunOutcome("s", Path("."), "FAIL", summary={"error_exit_code": None}).exit_code == 1


def test_compare_passes_the_rig_on_to_its_hil_run(tmp_path):
    args = _args("-i", "socketcan", "-c", "vcan1", "--fd", "--bus-kwargs", "x=1",
                 "--rig", "bench.toml", "--drive", "external", "--board-id", "17")
    argv = rig_argv(args)
    again = _args(*argv)
    for k in ("interface", "channel", "fd", "bus_kwargs", "rig", "drive", "board_id"):
        assert getattr(again, k) == getattr(args, k), k


def _hil(args: list[str], home: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
    env["HOME"] = str(home)
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def test_the_commands_refuse_a_bad_rig_in_one_line(tmp_path):
    bad = tmp_path / "bench.toml"
    bad.write_text("[rig]\ninterfce = 'pcan'\n")
    for cmd in (["run", str(SCENARIO), "--out", str(tmp_path / "o")], ["param", "dump"],
                ["drives"], ["suite", "paper", "--out", str(tmp_path / "o")]):
        out = _hil([*cmd, "--rig", str(bad)], tmp_path)
        assert out.returncode == 2, (cmd, out.stdout, out.stderr)
        last = out.stderr.strip().splitlines()[-1]
        assert last == f"hil {cmd[0]}: error: {bad}: rig.interfce: unknown key (known: " \
            "bitrate, board_id, bus_kwargs, channel, data_bitrate, drive, fd, interface, " \
            "node_id)", last
        assert "Traceback" not in out.stderr
    out = _hil(["run", str(SCENARIO), "--out", str(tmp_path / "o"), "-i", "virtual", "-c",
                "rig0"], tmp_path)
    assert out.returncode == 2, out.stdout + out.stderr
    assert out.stderr.strip().splitlines()[-1] == (
        "hil run: error: CAN bus virtual:rig0: the harness spawns its Linux firmware on "
        "SocketCAN only; run a drive on this bus with --drive external")
    assert not (tmp_path / "o" / "summary.json").exists()  # nothing started


def test_the_plugin_takes_the_rig_options(no_can_config, tmp_path):
    from hil.pytest_plugin import rig_from_options

    f = tmp_path / "bench.toml"
    f.write_text("[rig]\nchannel = 'vcan3'\nnode_id = 9\n")
    rig = rig_from_options({"rig": str(f), "channel": "vcan2", "drive": "external",
                            "board_id": "0x46480001", "bus_kwargs": "a=1 b=x",
                            "fd": "false", "bitrate": ""}.get)
    assert (rig.run_channel("the plugin"), rig.node_id, rig.drive, rig.board_id) == (
        "vcan2", 9, "external", 0x46480001)
    assert rig.bus.kwargs == {"a": "1", "b": "x"} and not rig.bus.fd
    with pytest.raises(pytest.UsageError, match=r"--hil-bitrate / hil_bitrate = 'fast': "):
        rig_from_options({"bitrate": "fast"}.get)
    with pytest.raises(pytest.UsageError, match=r"--hil-fd / hil_fd = 'yes': must be true"):
        rig_from_options({"fd": "yes"}.get)
    with pytest.raises(pytest.UsageError, match=r"node_id: must be an integer in \[1, 15\]"):
        rig_from_options({"node_id": "0"}.get)
    with pytest.raises(pytest.UsageError, match=r"bench\.toml: rig\.nodeid: unknown key"):
        f.write_text("[rig]\nnodeid = 9\n")
        rig_from_options({"rig": str(f)}.get)


def test_the_plugin_names_a_bus_runs_do_not_take(pytester: pytest.Pytester, no_can_config,
                                                 monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # this checkout's plugin, not an installed one
    pytester.makepyfile("def test_uses_rig(hil_rig, hil_mode):\n    assert hil_mode == 'sil'\n")
    pytester.makeini("[pytest]\nhil_interface = virtual\nhil_channel = rig0\n")
    r = pytester.runpytest_subprocess()
    r.stdout.fnmatch_lines(["forcehil rig: sil (auto: bus virtual:rig0: the pytest plugin "
                            "runs on SocketCAN only*"])
    r.assert_outcomes(passed=1)


def test_the_bitrate_check_takes_the_bitrate_a_python_can_bus_is_opened_at(tmp_path):
    """Off SocketCAN there is no kernel to ask: the bitrate the rig opens the adapter at is
    the bus's, from the command line or python-can's configuration alone."""
    out = tmp_path / "o"
    slow = _hil(["run", str(SCENARIO), "--out", str(out), "--mode", "wallclock",
                 "-i", "virtual", "-c", "bench", "-b", "500000"], tmp_path)
    assert slow.returncode == 2, slow.stdout + slow.stderr
    assert "firmware.period_s: 500000 bit/s (bench's, as the rig opens it) does not carry" \
        in slow.stderr and "Traceback" not in slow.stderr
    (tmp_path / ".canrc").write_text("[default]\ninterface = virtual\nchannel = bench\n"
                                     "bitrate = 1000000\n")
    named = _hil(["run", str(SCENARIO), "--out", str(out), "--set",
                  "scenario.bitrate_bps=5000000", "--set", "firmware.telemetry_decimation=10"],
                 tmp_path)
    assert named.returncode == 2, named.stdout + named.stderr
    assert "scenario.bitrate_bps: 1e+06 bit/s (bench's, as the rig opens it, not the 5e+06 " \
        "the scenario names)" in named.stderr
    assert not (out / "summary.json").exists()   # refused before anything started
