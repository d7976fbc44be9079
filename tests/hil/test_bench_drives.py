"""Drives the harness did not start, reached through python-can: `hil drives` on a bus with
two of them, a python-can configuration file alone choosing the bus, an slcan adapter (a
serial line) instead of SocketCAN, a v2 image flashed through that adapter, and the
failures a user meets on a bench."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from hil.rig import EXIT_BUS_OPEN, EXIT_NO_DRIVE
from tests.hil.slcan_pty import SlcanPty

pytestmark = pytest.mark.hil

ROOT = Path(__file__).resolve().parents[2]
CHANNEL = "vcan2"
NODES = (3, 5)


def _hil(args: list[str], home: Path, timeout_s: float = 300.0) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
    env["HOME"] = str(home)  # python-can's configuration files live there
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout_s)


@pytest.fixture(scope="module")
def two_drives(firmware_exe: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    flash = tmp_path_factory.mktemp("flash") / "drive.flash"  # the second has a boot stage
    procs = [subprocess.Popen([str(firmware_exe), "--channel", CHANNEL, "--node-id", str(n),
                               *(["--flash", str(flash)] if n == NODES[1] else [])])
             for n in NODES]
    time.sleep(1.0)
    try:
        yield
    finally:
        for p in procs:
            p.terminate()
            p.wait(timeout=10)


def test_drives_lists_every_node_on_the_bus(two_drives, tmp_path):
    out = _hil(["drives", "-i", "socketcan", "-c", CHANNEL, "--timeout-s", "20"], tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    rows = [line.split() for line in out.stdout.splitlines()[1:]]
    assert [int(r[0]) for r in rows] == list(NODES)
    assert all(r[1] == "IDLE" and r[2] == "1.0.0" for r in rows)
    assert rows[0][3] == "-" and rows[1][3].startswith("0x")  # board: only with a boot stage


def test_python_can_configuration_file_alone_selects_the_bus(two_drives, tmp_path):
    (tmp_path / ".canrc").write_text(f"[default]\ninterface = socketcan\nchannel = {CHANNEL}\n")
    out = _hil(["param", "get", "period_s", "mass_rfob_kg", "--node-id", str(NODES[1]),
                "--timeout-s", "20"], tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "period_s = 9.99999975e-05" in out.stdout and "mass_rfob_kg = 1 " in out.stdout
    out = _hil(["drives", "--timeout-s", "20"], tmp_path)
    assert out.returncode == 0 and len(out.stdout.splitlines()) == 1 + len(NODES), out.stdout


def test_slcan_adapter_reaches_the_drive(two_drives, tmp_path):
    with SlcanPty(CHANNEL, accept=(0x780, 0x7F0)) as pty:  # the UDS responses
        out = _hil(["param", "dump", "-i", "slcan", "-c", pty.path, "-b", "1000000",
                    "--node-id", str(NODES[0]), "--timeout-s", "30"], tmp_path)
        assert out.returncode == 0, out.stdout + out.stderr
        import protocols
        assert len(out.stdout.splitlines()) == len(protocols.load_params())
        assert pty.frames_to_bus > 0 and pty.frames_from_bus > 0
        out = _hil(["drives", "-i", "slcan", "-c", pty.path, "--timeout-s", "30"], tmp_path)
        assert out.returncode == 0, out.stdout + out.stderr
        assert [int(line.split()[0]) for line in out.stdout.splitlines()[1:]] == list(NODES)


FLASH_NODE = 7   # a drive of its own: flashing it leaves the two above at 1.0.0


def _flash_v2(tmp_path: Path, bus: list[str], transport: str,
              via_slcan: bool = False) -> None:
    """A v2 image flashed to a drive of its own (v1, with a boot stage) over ``bus``, the
    client's report naming ``transport``; then, seen from the bus itself, it runs v2."""
    import protocols
    from hil import image as img_mod
    from hil.flash.fwbuild import build_version
    from hil.flash.uds import BusOptions, uds_client

    did = protocols.load_uds()["dids"]
    key = img_mod.load_signing_key(ROOT / "tests" / "data" / "keys" / "TEST_ONLY_ed25519.key")
    image = tmp_path / "v2.fhimg"
    image.write_bytes(img_mod.build(build_version("2.0.0").read_bytes(), "2.0.0", key,
                                    rollback_counter=1).to_bytes())
    drive = subprocess.Popen([str(build_version("1.0.0")), "--channel", CHANNEL, "--node-id",
                              str(FLASH_NODE), "--flash", str(tmp_path / "drive.flash"),
                              "--watchdog-timeout-ms", "600000"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        args = ["flash", str(image), "--node-id", str(FLASH_NODE), "--timeout-s", "30",
                "--boot-timeout-s", "120", "--no-progress"]
        if via_slcan:
            with SlcanPty(CHANNEL, accept=(0x780, 0x7F0)) as pty:
                out = _hil([*args, "-i", "slcan", "-c", pty.path, "-b", "1000000"], tmp_path,
                           timeout_s=900.0)
                sent = pty.frames_to_bus
        else:
            out = _hil([*args, *bus], tmp_path, timeout_s=900.0)
        assert out.returncode == 0, out.stdout + out.stderr
        assert "1.0.0 -> 2.0.0 (slot A)" in out.stdout
        assert f"ISO-TP: {transport}" in out.stdout, out.stdout
        if via_slcan:
            assert sent > len(image.read_bytes()) / 7   # the image went through the adapter
        # Seen from the bus itself, not the adapter: the drive process now runs v2.
        with uds_client(BusOptions.socketcan(CHANNEL, FLASH_NODE), request_timeout_s=20) as c:
            assert c.read_data_by_identifier_first(did["sw_version"]) == "2.0.0"
            assert c.read_data_by_identifier_first(did["running_slot"]) == 1   # slot A
        assert drive.poll() is None
    finally:
        drive.terminate()
        drive.wait(timeout=10)


def test_slcan_adapter_flashes_a_v2_image(two_drives, tmp_path):
    _flash_v2(tmp_path, [], "can-isotp over python-can (the bus is slcan:", via_slcan=True)


def test_a_configuration_file_alone_selects_the_bus_to_flash(two_drives, tmp_path):
    (tmp_path / ".canrc").write_text(f"[default]\ninterface = socketcan\nchannel = {CHANNEL}\n")
    _flash_v2(tmp_path, [], "kernel CAN_ISOTP")


def test_bench_failures_name_the_bus_or_drive(two_drives, tmp_path):
    out = _hil(["param", "dump", "-i", "socketcan", "-c", "nosuch0"], tmp_path)
    assert out.returncode == EXIT_BUS_OPEN
    assert "cannot open CAN bus socketcan:nosuch0: no such network device" in out.stderr
    out = _hil(["drives", "-i", "socketcan", "-c", "vcan3"], tmp_path)  # nobody there
    assert out.returncode == EXIT_NO_DRIVE and "no drive answered on socketcan:vcan3" in out.stderr
    out = _hil(["param", "dump", "-i", "socketcan", "-c", CHANNEL, "--node-id", "9",
                "--timeout-s", "2"], tmp_path)
    assert out.returncode == 20 and "no answer" in out.stderr.splitlines()[-1], out.stderr
    assert "Traceback" not in out.stderr
