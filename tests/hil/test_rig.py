"""Opening a bus in python-can's terms: what the user gave, else python-can's own
configuration; an adapter that cannot be opened is one line naming the bus and the cause,
with its own exit code (no traceback). These need no CAN in the kernel."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hil.rig import EXIT_BUS_OPEN, BusConfig, BusOpenError, open_bus

ROOT = Path(__file__).resolve().parents[2]


def _hil(args: list[str], home: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
    env["HOME"] = str(home)  # python-can's configuration files live there
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], cwd=home, env=env,
                          capture_output=True, text=True, timeout=120)


def test_python_can_configuration_fills_what_is_not_given(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    for k in [k for k in os.environ if k.startswith("CAN_")]:
        monkeypatch.delenv(k)
    (tmp_path / ".canrc").write_text("[default]\ninterface = slcan\nchannel = /dev/ttyX9\n"
                                     "bitrate = 500000\n")
    assert BusConfig().resolved()["interface"] == "slcan"
    r = BusConfig(channel="/dev/ttyACM3").resolved()
    assert r["channel"] == "/dev/ttyACM3" and r["bitrate"] == 500000
    assert BusConfig("socketcan", "can0").describe() == "socketcan:can0"


@pytest.mark.parametrize(("args", "words"), [
    ([], "no bus given: name one with -i/--interface and -c/--channel"),
    (["-i", "pcan", "-c", "PCAN_USBBUS1"], "cannot open CAN bus pcan:PCAN_USBBUS1: pcanbasic"),
    (["-i", "slcan", "-c", "/dev/nonexistent-tty"], "cannot open CAN bus slcan:/dev/nonexist"),
    (["-i", "kvaser", "-c", "0"], "cannot open CAN bus kvaser:0"),
])
def test_adapter_that_cannot_be_opened_exits_30_with_one_line(tmp_path, args, words):
    for cmd in (["param", "dump"], ["drives"]):
        out = _hil([*cmd, *args], tmp_path)
        assert out.returncode == EXIT_BUS_OPEN, out.stdout + out.stderr
        # python-can may log its own warning first; the last line is ours
        last = out.stderr.strip().splitlines()[-1]
        assert last.startswith(f"hil {cmd[0]}: error: ") and words in last
        assert "Traceback" not in out.stderr


def test_open_bus_names_the_bus_and_cause():
    with pytest.raises(BusOpenError, match=r"nosuch:x: Unknown interface type"):
        open_bus(BusConfig("nosuch", "x"))
