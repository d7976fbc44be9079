"""The run path's choice of per-tick I/O from the rig's bus (no CAN needed)."""

from __future__ import annotations

import pytest

from hil.errors import HilError
from hil.rig import BusConfig
from hil.run import run_scenario
from hil.scenario import load_scenario
from plant_emulator.lockstep import PYCAN_ENV, use_pycan
from tests.hil.test_hil_rig_faults import SCENARIO


def test_socketcan_keeps_the_raw_path_unless_forced(monkeypatch):
    monkeypatch.delenv(PYCAN_ENV, raising=False)
    assert not use_pycan("socketcan")
    assert use_pycan("socketcan", force=True)
    assert use_pycan("pcan") and use_pycan("slcan", force=False)
    monkeypatch.setenv(PYCAN_ENV, "1")
    assert use_pycan("socketcan")


def test_spawning_the_linux_firmware_off_socketcan_is_refused_naming_the_bus(tmp_path):
    with pytest.raises(HilError, match=r"CAN bus virtual:bench0: .* SocketCAN only"):
        run_scenario(load_scenario(SCENARIO), tmp_path,
                     bus_cfg=BusConfig(interface="virtual", channel="bench0"))
