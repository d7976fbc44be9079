"""Flashing over vcan: a v2 image boots and reports v2; a payload modified after signing
is refused and v2 keeps running; refusals by class; a first boot that dies rolls back;
parameters over UDS; the firmware's ISO-TP against the kernel's CAN_ISOTP.

One drive process (the v1 build as boot stage, a flash file) for the module: the VM is
slow (TCG), so the cases are few and share state, in order."""

from __future__ import annotations

import hashlib
import os
import socket
import struct
import subprocess
import time
from pathlib import Path

import can
import pytest

import protocols
from hil import image as img_mod
from hil.flash import errors as fe
from hil.flash.client import flash_image
from hil.flash.fwbuild import build_version
from hil.flash.params import apply_params, read_params, write_params
from hil.flash.uds import BusOptions, uds_client
from protocols.codec import MessageCodec

pytestmark = pytest.mark.hil

ROOT = Path(__file__).resolve().parents[2]
KEYS = ROOT / "tests" / "data" / "keys"
CHANNEL = "vcan3"
NODE = 2
OPTS = BusOptions.socketcan(CHANNEL, NODE)
TIMEOUT_S = 10.0      # per request, for TCG
BOOT_TIMEOUT_S = 60.0


class Drive:
    def __init__(self, exe: Path, flash: Path, log: Path) -> None:
        self.exe, self.flash, self.log = exe, flash, log
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self, env: dict[str, str] | None = None) -> None:
        self.stop()
        e = {k: v for k, v in os.environ.items() if not k.startswith("FORCEHIL_BOOT")}
        e.update(env or {})
        self.proc = subprocess.Popen(
            [str(self.exe), "--channel", CHANNEL, "--node-id", str(NODE), "--flash",
             str(self.flash), "--watchdog-timeout-ms", "600000"],
            stdin=subprocess.DEVNULL, stdout=self.log.open("ab"), stderr=subprocess.STDOUT,
            env=e)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)
        self.proc = None

    def version(self) -> str:
        deadline = time.monotonic() + BOOT_TIMEOUT_S
        while True:
            try:
                with uds_client(OPTS, request_timeout_s=TIMEOUT_S) as c:
                    return str(c.read_data_by_identifier_first(0xF189))
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)


@pytest.fixture(scope="module")
def payloads() -> dict[str, bytes]:
    return {v: build_version(v).read_bytes() for v in ("1.0.0", "2.0.0", "3.0.0")}


@pytest.fixture(scope="module")
def key() -> object:
    return img_mod.load_signing_key(KEYS / "TEST_ONLY_ed25519.key")


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Drive:
    d = tmp_path_factory.mktemp("drive")
    drv = Drive(build_version("1.0.0"), d / "flash.bin", d / "fw.log")
    drv.start()
    yield drv
    drv.stop()
    print(drv.log.read_text(errors="replace")[-3000:])


def _status_version(timeout_s: float = 30.0) -> tuple[int, int, int]:
    sid = protocols.frame_id("STATUS", NODE)
    db = protocols.load_db()
    with can.Bus(interface="socketcan", channel=CHANNEL,
                 can_filters=[{"can_id": sid, "can_mask": 0x7FF}]) as bus:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = bus.recv(1.0)
            if m is not None and m.arbitration_id == sid:
                s = db.decode_message("STATUS", m.data)
                return int(s["fw_major"]), int(s["fw_minor"]), int(s["fw_patch"])
    raise AssertionError("no STATUS frame")


def test_flash_v2_boots_then_tampered_image_is_refused(drive: Drive, payloads, key) -> None:
    assert drive.version() == "1.0.0"
    v2 = img_mod.build(payloads["2.0.0"], "2.0.0", key, rollback_counter=1)
    rep = flash_image(OPTS, v2, request_timeout_s=TIMEOUT_S, boot_timeout_s=BOOT_TIMEOUT_S)
    assert rep.new.version == "2.0.0" and rep.new.running_slot == 1
    assert _status_version() == (2, 0, 0)
    assert drive.proc is not None and drive.proc.poll() is None   # same process, new image

    v3 = img_mod.build(payloads["3.0.0"], "3.0.0", key, rollback_counter=1)
    bad = bytearray(v3.payload)
    bad[len(bad) // 2] ^= 0x01                      # modified after signing
    tampered = img_mod.Image(v3.header, bytes(bad))
    with pytest.raises(fe.CorruptImageError, match=r"checkMemory.*SHA-256"):
        flash_image(OPTS, tampered, request_timeout_s=TIMEOUT_S)
    assert drive.version() == "2.0.0"
    assert _status_version() == (2, 0, 0)


def _flash_hash(drive: Drive) -> str:
    return hashlib.sha256(drive.flash.read_bytes()).hexdigest()


def test_refusals_each_with_its_class(drive: Drive, payloads, key) -> None:
    other = img_mod.load_signing_key(KEYS / "TEST_ONLY_other_ed25519.key")
    p = payloads["3.0.0"]
    cases = [
        (img_mod.build(p, "3.0.0", None, rollback_counter=1), fe.UnsignedImageError, 10),
        (img_mod.build(p, "3.0.0", key, board_id=0x1234, rollback_counter=1),
         fe.WrongBoardError, 12),
        (img_mod.build(p, "3.0.0", key, rollback_counter=0), fe.RollbackRefusedError, 13),
        (img_mod.build(p + bytes(600 * 1024), "3.0.0", key, rollback_counter=1),
         fe.ImageTooLargeError, 14),
    ]
    for local in (True, False):   # refused by the client, then by the drive's erase routine
        for image, cls, code in cases:
            before = _flash_hash(drive)
            with pytest.raises(cls) as ei:
                flash_image(OPTS, image, local_checks=local, request_timeout_s=TIMEOUT_S)
            assert ei.value.exit_code == code
            assert ("local check" in str(ei.value)) == local
            assert _flash_hash(drive) == before, "nothing may be erased"
    untrusted = img_mod.build(p, "3.0.0", other, rollback_counter=1)
    for local in (True, False):   # a key the drive does not trust: refused before any erase
        before = _flash_hash(drive)
        with pytest.raises(fe.UnknownKeyError) as ei:
            flash_image(OPTS, untrusted, local_checks=local, request_timeout_s=TIMEOUT_S)
        assert ei.value.exit_code == 16
        assert _flash_hash(drive) == before, "nothing may be erased"
    # ... and one that claims a trusted key's id: found by the signature check
    forged = img_mod.build(p, "3.0.0", other, rollback_counter=1)
    forged.header.key_id = img_mod.key_id(key.verify_key.encode())
    with pytest.raises(fe.BadSignatureError) as ei:
        flash_image(OPTS, forged, request_timeout_s=TIMEOUT_S)
    assert ei.value.exit_code == 11
    assert drive.version() == "2.0.0"


def test_first_boot_failure_rolls_back(drive: Drive, payloads, key) -> None:
    drive.start({"FORCEHIL_TEST_FAIL_SELFTEST": "1"})   # the trial image dies before confirming
    assert drive.version() == "2.0.0"
    v3 = img_mod.build(payloads["3.0.0"], "3.0.0", key, rollback_counter=2)
    with pytest.raises((fe.NoResponseError, fe.NotUpdatedError)):
        flash_image(OPTS, v3, request_timeout_s=TIMEOUT_S, boot_timeout_s=8.0)
    assert drive.proc is not None
    drive.proc.wait(30)
    drive.start()                                        # power cycle
    assert drive.version() == "2.0.0"


def test_params_over_uds(drive: Drive) -> None:
    got = write_params(CHANNEL, NODE, {"mass_rfob_kg": 0.8, "lead_enabled": 1})
    assert got["mass_rfob_kg"] == pytest.approx(0.8, rel=1e-7)
    assert read_params(CHANNEL, NODE, ["mass_rfob_kg"])["mass_rfob_kg"] == got["mass_rfob_kg"]
    import udsoncan.exceptions as uexc
    with uds_client(OPTS, request_timeout_s=TIMEOUT_S) as c:
        with pytest.raises(uexc.NegativeResponseException) as ei:
            c.write_data_by_identifier(0x2104, 0.5)          # default session
        assert ei.value.response.code == 0x7F
        c.change_session(3)
        with pytest.raises(uexc.NegativeResponseException) as ei:
            c.write_data_by_identifier(0x2104, 5000.0)       # mass_rfob_kg max 1000
        assert ei.value.response.code == 0x31
        # ENABLED: a FORCE command, then a write is refused
        with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
            # through the project's codec: COMMAND carries its E2E CRC (protocols/e2e.toml)
            cmd = MessageCodec("COMMAND", NODE)
            data = cmd.encode({"mode": 1, "clear_fault": 0, "seq": 1, "force_cmd_n": 0.0})
            bus.send(can.Message(arbitration_id=protocols.frame_id("COMMAND", NODE), data=data,
                                 is_extended_id=False))
            time.sleep(0.5)
            assert c.read_data_by_identifier_first(0xF1A5) == 2
            with pytest.raises(uexc.NegativeResponseException) as ei:
                c.write_data_by_identifier(0x2104, 0.9)
            assert ei.value.response.code == 0x22
            data = cmd.encode({"mode": 0, "clear_fault": 0, "seq": 2, "force_cmd_n": 0.0})
            bus.send(can.Message(arbitration_id=protocols.frame_id("COMMAND", NODE), data=data,
                                 is_extended_id=False))



def test_apply_params_takes_a_table_in_any_order(drive: Drive) -> None:
    # g_dob x period_s must stay below 1: 15000 rad/s is refused at the default 100 us and
    # fits once period_s is 50 us, whichever comes first in the table.
    defaults = {n: p.default for n, p in protocols.load_params().items()}
    want = {**defaults, "g_dob_rad_per_s": 15000.0, "period_s": 5e-5, "mass_rfob_kg": 0.7}
    want = {"g_dob_rad_per_s": want.pop("g_dob_rad_per_s"), **want}
    apply_params(CHANNEL, NODE, defaults, request_timeout_s=TIMEOUT_S)  # earlier tests' values
    held, written = apply_params(CHANNEL, NODE, want, request_timeout_s=TIMEOUT_S)
    assert set(written) == {"g_dob_rad_per_s", "period_s", "mass_rfob_kg"}
    assert held["g_dob_rad_per_s"] == 15000.0 and held["mass_rfob_kg"] == pytest.approx(0.7)
    # a value the drive refuses with the others (1.5 at 50 us) names the parameter; the
    # drive keeps what it held
    with pytest.raises(fe.NegativeResponseError, match=r"g_dob_rad_per_s=30000.* other param"):
        apply_params(CHANNEL, NODE, {"g_dob_rad_per_s": 30000.0}, request_timeout_s=TIMEOUT_S)
    assert read_params(CHANNEL, NODE, ["g_dob_rad_per_s"])["g_dob_rad_per_s"] == 15000.0
    # back to the defaults: period_s first is refused until g_dob has come down
    _, written = apply_params(CHANNEL, NODE, defaults, request_timeout_s=TIMEOUT_S)
    assert set(written) == {"g_dob_rad_per_s", "period_s", "mass_rfob_kg"}


SOL_CAN_ISOTP = 106
CAN_ISOTP_OPTS = 1
CAN_ISOTP_TX_PADDING = 0x004


@pytest.mark.skipif(not hasattr(socket, "CAN_ISOTP"), reason="no CAN_ISOTP in this Python")
def test_firmware_isotp_against_kernel_can_isotp(drive: Drive) -> None:
    req, resp = protocols.frame_id("UDS_REQUEST", NODE), protocols.frame_id("UDS_RESPONSE", NODE)
    version = drive.version()   # before the socket: it would also see this exchange
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_DGRAM, socket.CAN_ISOTP)
    except OSError as e:
        pytest.skip(f"kernel has no CAN_ISOTP: {e}")
    with s:
        # flags, frame_txtime, ext_address, txpad_content, rxpad_content, rx_ext_address
        s.setsockopt(SOL_CAN_ISOTP, CAN_ISOTP_OPTS,
                     struct.pack("=IIBBBB", CAN_ISOTP_TX_PADDING, 0, 0, 0xCC, 0, 0))
        s.bind((CHANNEL, resp, req))
        s.settimeout(TIMEOUT_S)
        s.send(bytes([0x22, 0xF1, 0x89]))                     # single frame both ways
        assert s.recv(4095) == b"\x62\xf1\x89" + version.encode()
        dids = [p.did for p in protocols.load_params().values()]   # 31-byte request, multi-frame
        s.send(bytes([0x22]) + b"".join(struct.pack(">H", d) for d in dids))
        r = s.recv(4095)                                        # 91-byte response, multi-frame
        assert r[0] == 0x62 and len(r) == 1 + 6 * len(dids)
        vals = {struct.unpack(">H", r[1 + 6 * i:3 + 6 * i])[0]:
                struct.unpack(">f", r[3 + 6 * i:7 + 6 * i])[0] for i in range(len(dids))}
        assert vals[0x2100] == pytest.approx(1e-4, rel=1e-6)
