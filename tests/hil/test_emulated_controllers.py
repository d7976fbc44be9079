"""Real CAN controller drivers instead of vcan: QEMU's emulated SJA1000s (kvaser_pci) on one
emulated bus, driven by the guest kernel's kvaser_pci/sja1000 drivers as can0 and can1
(`python -m hil.vcan exec --can-controllers 2`, as `make test-hil` starts the VM). The drive
on can0, the harness on can1: Table 1 passes with the measurements it has on vcan, and the
bitrate check takes the bus's bitrate from can1's kernel driver.

Where the VM was not asked for controllers ($FORCEHIL_CAN_CONTROLLERS unset) there is nothing
to test; where it was, missing controllers fail."""

from __future__ import annotations

import json
import os
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hil.rig import kernel_bitrate
from hil.scenario import load_scenario
from hil.vcan import CAN_BITRATE_ENV, CAN_CONTROLLERS_ENV

pytestmark = [
    pytest.mark.hil,
    pytest.mark.skipif(
        CAN_CONTROLLERS_ENV not in os.environ,
        reason="no emulated CAN controllers asked for: run in the VM with "
        "`python -m hil.vcan exec --can-controllers 2` (make test-hil does)",
    ),
]

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper" / "table1" / "ktn1.0_mn1.0.toml"
NODE = 4
# wall-clock figures of the run, not its result: they differ from run to run
WALL_CLOCK_KINDS = {"timing"}


def _ip_link(dev: str) -> dict[str, Any]:
    out = subprocess.run(["ip", "-details", "-statistics", "-json", "link", "show", "dev", dev],
                         capture_output=True, text=True, check=True).stdout
    link: dict[str, Any] = json.loads(out)[0]
    return link


@pytest.fixture(scope="module")
def controllers() -> list[str]:
    want = int(os.environ[CAN_CONTROLLERS_ENV])
    assert want >= 2, f"{CAN_CONTROLLERS_ENV}={want}: the drive and the harness need two"
    names = ["can0", "can1"]
    for n in names:
        assert Path(f"/sys/class/net/{n}").exists(), f"{n} was asked for and is absent"
        link = _ip_link(n)
        assert link["linkinfo"]["info_kind"] == "can"  # a controller's driver, not vcan
        assert link["parentbus"] == "pci"
        assert "UP" in link["flags"]
        assert kernel_bitrate(n) == int(os.environ[CAN_BITRATE_ENV]) == 1_000_000
    assert kernel_bitrate("vcan1") is None  # vcan has no wire and no bitrate
    return names


@pytest.fixture
def drive_on(tmp_path: Path, firmware_exe: Path) -> Iterator[Any]:
    """Start the Linux firmware on its own on a channel (the harness did not start it)."""
    procs: list[subprocess.Popen[bytes]] = []
    logs = []

    def start(channel: str) -> subprocess.Popen[bytes]:
        log = (tmp_path / f"firmware-{channel}.log").open("w")
        logs.append(log)
        # its watchdog must outlast a round trip of the emulated machine
        p = subprocess.Popen([str(firmware_exe), "--channel", channel, "--node-id", str(NODE),
                              "--watchdog-timeout-ms", "60000"], stdout=log,
                             stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        procs.append(p)
        time.sleep(1.0)
        assert p.poll() is None, (tmp_path / f"firmware-{channel}.log").read_text()
        return p

    yield start
    for p in procs:
        p.terminate()
        p.wait(timeout=10)
    for log in logs:
        log.close()


def _hil_run(out: Path, channel: str, *extra: str) -> subprocess.CompletedProcess[str]:
    # output to a file: the recorder's processes outlive `hil run` by a moment
    out.mkdir(parents=True, exist_ok=True)
    log = out / "hil-run.log"
    with log.open("w") as f:
        p = subprocess.run([sys.executable, "-m", "hil.cli", "run", str(SCENARIO), "--out",
                            str(out), "--channel", channel, "--drive", "external",
                            "--node-id", str(NODE), *extra], cwd=ROOT, stdout=f,
                           stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, timeout=900)
    return subprocess.CompletedProcess(p.args, p.returncode, log.read_text(), "")


def _results(summary: dict[str, Any]) -> dict[str, Any]:
    return {m["name"]: (m["value"], m["outcome"]) for m in summary["measurements"]
            if m["kind"] not in WALL_CLOCK_KINDS}


def test_table1_across_two_emulated_controllers_as_on_vcan(controllers, drive_on, tmp_path):
    drive_on("can0")
    drive_on("vcan1")
    summaries = {}
    for channel in ("can1", "vcan1"):
        out = _hil_run(tmp_path / channel, channel)
        assert out.returncode == 0, out.stdout
        s = json.loads((tmp_path / channel / "summary.json").read_text())
        assert s["verdict"] == "PASS", out.stdout
        assert s["metrics"]["ticks"] == s["metrics"]["ticks_planned"] == 20000
        assert s["metrics"]["drive_counters"]["late"] == 0
        summaries[channel] = s
    # the frames went over the emulated bus: the drive's controller sent what the harness's got
    assert _ip_link("can0")["stats64"]["tx"]["packets"] >= 20000
    # lockstep is in virtual time: the same result to the bit on either bus, but for what
    # the recorder lost: the emulated SJA1000's 64-byte receive FIFO overruns when the
    # machine is loaded, as a real one does when its host is late, and the kernel counts it
    a, b = _results(summaries["can1"]), _results(summaries["vcan1"])
    assert summaries["vcan1"]["trace_counts"]["/drive/telemetry"] == 20000
    if summaries["can1"]["trace_counts"]["/drive/telemetry"] < 20000:
        rx = _ip_link("can1")["stats64"]["rx"]
        seen = rx.get("over_errors", 0) + rx.get("dropped", 0) + rx.get("missed", 0) \
            + summaries["can1"]["bus"]["kernel_drops"]
        assert seen > 0, f"telemetry lost on can1 and nothing counted it: {rx}"
        for telemetry_based in ("rfob_bias", "rfob_lag"):  # the drive's estimate, recorded
            a.pop(telemetry_based)
            b.pop(telemetry_based)
    assert a == b
    rates = {c: s["metrics"]["ticks_per_s"] for c, s in summaries.items()}
    print(f"\nlockstep rate, same VM: can1 (emulated SJA1000) {rates['can1']:.0f} ticks/s, "
          f"vcan1 {rates['vcan1']:.0f} ticks/s")


def test_the_bitrate_check_takes_the_bus_bitrate_from_its_kernel(controllers, tmp_path):
    # 2.2 frames a tick at 10 kHz need 2.97 Mbit/s: the 5 Mbit/s the scenario names carry it...
    sets = ["--set", "scenario.bitrate_bps=5000000", "--set", "firmware.telemetry_decimation=10"]
    load_scenario(SCENARIO, {"scenario.bitrate_bps": 5_000_000,
                             "firmware.telemetry_decimation": 10})
    # ...can1's 1 Mbit/s does not: refused before anything starts (no drive is needed)
    out = _hil_run(tmp_path / "named", "can1", *sets)
    assert out.returncode == 2, out.stdout
    assert ("scenario.bitrate_bps: 1e+06 bit/s (can1's, from its kernel, not the 5e+06 the "
            "scenario names) does not carry 2.2 frames per tick") in out.stdout
    assert "at most 3367 ticks/s fit" in out.stdout
    assert not (tmp_path / "named" / "summary.json").exists()
    # a wall-clock run must fit the bus whatever the scenario names: Table 1 at 10 kHz with
    # telemetry every tick needs 5.4 Mbit/s
    out = _hil_run(tmp_path / "wallclock", "can1", "--mode", "wallclock")
    assert out.returncode == 2, out.stdout
    assert "firmware.period_s: 1e+06 bit/s (can1's, from its kernel)" in out.stdout
    assert "at most 1852 ticks/s fit" in out.stdout
    assert not (tmp_path / "wallclock" / "summary.json").exists()


def test_the_emulated_controller_never_leaves_error_active(controllers):
    """QEMU's SJA1000 completes every transmission at once (no ACK, no bit timing, error
    counters read 0, error frames unsupported: hw/net/can/can_sja1000.c): a controller alone
    on the bus, which on a real bus goes error passive for want of an ACK, stays ERROR-ACTIVE.
    So error passive and bus-off cannot be shown on it; this pins that down."""
    subprocess.run(["ip", "link", "set", "can0", "down"], check=True)
    try:
        before = _ip_link("can1")["stats64"]["tx"]["packets"]
        with socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            s.bind(("can1",))
            for i in range(300):  # > 256 ACK errors: a real SJA1000 would be bus-off by now
                s.send(struct.pack("=IB3x8s", 0x555, 8, bytes([i & 0xFF]) * 8))
                time.sleep(0.001)
        time.sleep(0.2)
        link = _ip_link("can1")
        info = link["linkinfo"]["info_data"]
        assert link["stats64"]["tx"]["packets"] - before == 300  # all "sent", none ACKed
        assert info["state"] == "ERROR-ACTIVE"
        assert info["berr_counter"] == {"tx": 0, "rx": 0}
    finally:
        subprocess.run(["ip", "link", "set", "can0", "up"], check=True)
