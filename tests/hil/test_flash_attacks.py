"""The attack table over vcan (docs/security.md): the emulated drive (the v1 test build as
boot stage, a flash file) against what someone who has read this repository could try.

| attack | expected |
|---|---|
| the TEST secret on a provisioned drive | 0x35 invalidKey; its derived secret unlocks it |
| one drive's secret on another drive | 0x35: each drive has its own |
| provision a drive again | refused (0x22): the secret is written once |
| replay a recorded flash session | sendKey 0x35 (a new seed), programming 0x33/0x24, no write |
| downgrade (lower anti-rollback counter) | refused by the client and the drive's erase |
| image signed by a revoked key | refused (revoked_key) by client and drive, nothing erased |
| replayed, forged or self-serving key update | refused (stale, unknown or revoked signer) |
| seeds across resets | never the same twice, over ECUResets and power cycles |
| SecurityAccess brute force | 3 wrong keys, then 0x37 for 10 s, also after a power cut |

Parameter writes outside the extended session or while ENABLED: test_flash_hil.py
(test_params_over_uds). One drive for the module, in order: the VM is slow."""

from __future__ import annotations

import hashlib
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
import udsoncan.exceptions as uexc

import protocols
from hil import image as img_mod
from hil.flash import errors as fe
from hil.flash import security
from hil.flash.client import VERDICTS, flash_image, push_key_update, read_keys
from hil.flash.fwbuild import build_version
from hil.flash.uds import TEST_SECURITY_SECRET, BusOptions, security_key, uds_client
from hil.image import keyupdate, signers
from protocols.isotp import parse_first_frame

pytestmark = pytest.mark.hil

ROOT = Path(__file__).resolve().parents[2]
KEYS = ROOT / "tests" / "data" / "keys"
CHANNEL = "vcan2"
NODE, NODE_B = 4, 5
OPTS, OPTS_B = BusOptions.socketcan(CHANNEL, NODE), BusOptions.socketcan(CHANNEL, NODE_B)
TIMEOUT_S = 15.0      # per request: TCG on a shared machine
BOOT_TIMEOUT_S = 120.0
BOARD = img_mod.DEFAULT_BOARD_ID
SOL_CAN_ISOTP, CAN_ISOTP_OPTS, CAN_ISOTP_TX_PADDING = 106, 1, 0x004
SLOT_BYTES = 512 * 1024  # BOARD_SLOT_SIZE of the Linux port


class Drive:
    def __init__(self, exe: Path, node: int, d: Path) -> None:
        self.exe, self.node = exe, node
        self.flash, self.log = d / f"flash{node}.bin", d / f"fw{node}.log"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        env = {k: v for k, v in os.environ.items() if not k.startswith("FORCEHIL_BOOT")}
        self.proc = subprocess.Popen(
            [str(self.exe), "--channel", CHANNEL, "--node-id", str(self.node), "--flash",
             str(self.flash), "--watchdog-timeout-ms", "600000"],
            stdin=subprocess.DEVNULL, stdout=self.log.open("ab"), stderr=subprocess.STDOUT,
            env=env)

    def power_cut(self) -> None:
        """SIGKILL: nothing is written on the way down, as when the power goes."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(10)
        self.proc = None

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)
        self.proc = None

    def wait_up(self, opts: BusOptions) -> str:
        deadline = time.monotonic() + BOOT_TIMEOUT_S
        while True:
            try:
                with uds_client(opts, request_timeout_s=TIMEOUT_S) as c:
                    return str(c.read_data_by_identifier_first(0xF189))
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)

    def flash_hash(self) -> str:
        """Of the two image slots, the end of the flash file (port/linux/boot_stage.h). The
        metadata sectors before them change on purpose when an attack is refused: the
        SecurityAccess attempt counter survives resets there."""
        return hashlib.sha256(self.flash.read_bytes()[-2 * SLOT_BYTES:]).hexdigest()


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("attacks")
    security.master_keygen(d / "master")
    return d


@pytest.fixture(scope="module")
def master(work: Path) -> bytes:
    m = security.load_master(work / "master")
    assert m is not None
    return m


@pytest.fixture(scope="module")
def fw() -> dict[str, Path]:
    """The stripped executables (built on the host by `make test-hil`: this only checks)."""
    return {v: build_version(v) for v in ("1.0.0", "2.0.0", "3.0.0")}


@pytest.fixture(scope="module")
def drive(work: Path, fw: dict[str, Path]):
    drv = Drive(fw["1.0.0"], NODE, work)
    drv.start()
    drv.wait_up(OPTS)
    yield drv
    drv.stop()
    print(drv.log.read_text(errors="replace")[-3000:])


@pytest.fixture(scope="module")
def key():
    return img_mod.load_signing_key(KEYS / "TEST_ONLY_ed25519.key")


def _hil(args: list[str], out: Path) -> int:
    """`hil ARGS`, output to a file (no pipes under pytest); returns the exit status."""
    with out.open("w") as f:
        return subprocess.run([sys.executable, "-m", "hil.cli", *args], stdout=f,
                              stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                              cwd=ROOT, timeout=300).returncode


def _try_key(opts: BusOptions, secret: bytes, session: int = 3) -> int:
    """SecurityAccess with secret: 0 unlocked, else the NRC."""
    with uds_client(opts, secret, TIMEOUT_S) as c:
        c.change_session(session)
        try:
            c.unlock_security_access(1)
            return 0
        except uexc.NegativeResponseException as e:
            return e.response.code


def _seed(opts: BusOptions) -> bytes:
    with uds_client(opts, request_timeout_s=TIMEOUT_S) as c:
        c.change_session(3)
        return bytes(c.request_seed(1).service_data.seed)


def test_provision_gives_each_drive_its_own_secret(drive: Drive, work: Path, master: bytes,
                                                   fw: dict[str, Path]) -> None:
    t0 = time.monotonic()
    args = ["provision", "--security-master", str(work / "master"), "-i", "socketcan", "-c",
            CHANNEL, "--timeout-s", str(TIMEOUT_S)]
    assert _try_key(OPTS, TEST_SECURITY_SECRET) == 0   # a test build, unprovisioned
    assert _hil([*args, "--node-id", str(NODE)], work / "prov.txt") == 0, \
        (work / "prov.txt").read_text()
    dev = bytes.fromhex((work / "prov.txt").read_text().split("device id ")[1].split(";")[0])
    assert _try_key(OPTS, TEST_SECURITY_SECRET) == 0x35   # the TEST secret is gone
    assert _try_key(OPTS, security.derive_secret(master, dev)) == 0          # resets attempts
    # written once: a second provisioning is refused and changes nothing
    assert _hil([*args, "--node-id", str(NODE)], work / "prov2.txt") == 21
    assert "already provisioned" in (work / "prov2.txt").read_text()
    # a second drive gets another device id and secret; neither opens the other
    other = Drive(fw["1.0.0"], NODE_B, work)
    other.start()
    try:
        other.wait_up(OPTS_B)
        dev_b = security.provision(OPTS_B, master, request_timeout_s=TIMEOUT_S).device_id
        assert dev_b != dev
        assert security.derive_secret(master, dev_b) != security.derive_secret(master, dev)
        assert _try_key(OPTS_B, security.derive_secret(master, dev)) == 0x35
        assert _try_key(OPTS_B, security.derive_secret(master, dev_b)) == 0
    finally:
        other.stop()
    print(f"provisioning rows: {time.monotonic() - t0:.1f} s")


class Recorder:
    """Every frame the tester sends to the drive's request id, recorded by a process of
    its own (data/record_requests.py)."""

    def __init__(self, req_id: int, out: Path) -> None:
        self.out = out
        self.proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).parent / "data" / "record_requests.py"),
             CHANNEL, hex(req_id), str(out)], stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)
        assert self.proc.stdout is not None
        assert self.proc.stdout.readline().strip() == b"ready"   # bound before the flash

    def stop(self) -> list[bytes]:
        self.proc.terminate()
        tail, _ = self.proc.communicate(timeout=30)
        assert tail.split() == [b"dropped", b"0"], \
            f"the request recorder lost frames to its receive buffer: {tail!r}"
        return [bytes.fromhex(ln) for ln in self.out.read_text().split()]


def _requests(frames: list[bytes]) -> list[bytes]:
    """The UDS requests in recorded ISO-TP frames (flow control frames left out)."""
    out: list[bytes] = []
    cur, want = bytearray(), 0
    for f in frames:
        kind = f[0] >> 4
        if kind == 0:
            out.append(bytes(f[1:1 + (f[0] & 0xF)]))
        elif kind == 1:
            want, at = parse_first_frame(f)
            cur = bytearray(f[at:8])
        elif kind == 2 and want:
            cur += f[1:8]
            if len(cur) >= want:
                out.append(bytes(cur[:want]))
                want = 0
    return out


def test_replay_of_a_recorded_flash_session_is_refused(drive: Drive, key, master: bytes,
                                                       fw: dict[str, Path],
                                                       work: Path) -> None:
    t0 = time.monotonic()
    rec = Recorder(protocols.frame_id("UDS_REQUEST", NODE), work / "session.hex")
    v2 = img_mod.build(fw["2.0.0"].read_bytes(), "2.0.0", key, rollback_counter=1)
    rep = flash_image(OPTS, v2, master=master, request_timeout_s=TIMEOUT_S,
                      boot_timeout_s=BOOT_TIMEOUT_S)
    reqs = _requests(rec.stop())
    assert rep.new.version == "2.0.0"
    t_flash = time.monotonic() - t0
    sids = [r[0] for r in reqs]
    assert 0x27 in sids and 0x34 in sids and sids.count(0x36) >= rep.blocks   # + retries
    # the replay: every request as recorded, through the kernel's ISO-TP; the TransferData
    # blocks after the first two are answered alike and left out (VM time)
    before = drive.flash_hash()
    s = socket.socket(socket.AF_CAN, socket.SOCK_DGRAM, socket.CAN_ISOTP)
    answers: list[tuple[bytes, bytes]] = []
    with s:
        s.setsockopt(SOL_CAN_ISOTP, CAN_ISOTP_OPTS,
                     struct.pack("=IIBBBB", CAN_ISOTP_TX_PADDING, 0, 0, 0xCC, 0, 0))
        s.bind((CHANNEL, protocols.frame_id("UDS_RESPONSE", NODE),
                protocols.frame_id("UDS_REQUEST", NODE)))
        # a session change may restart the drive into its boot stage: as long as a boot
        s.settimeout(BOOT_TIMEOUT_S)
        blocks = 0
        for r in reqs:
            if r[0] == 0x36:
                blocks += 1
                if blocks > 2:
                    continue
            if r[0] == 0x11:
                break       # the recorded ECUReset: the drive would only restart
            s.send(r)
            if len(r) > 1 and r[0] == 0x3E and r[1] & 0x80:
                continue    # a TesterPresent the client sent with no answer asked for
            while True:
                a = s.recv(4095)
                if not (a[0] == 0x7F and a[2] == 0x78):
                    break
            answers.append((r, a))
    def answer(prefix: bytes) -> bytes:
        return next(a for r, a in answers if r.startswith(prefix))
    assert answer(b"\x27\x01")[0] == 0x67                    # a seed: a new one
    assert answer(b"\x27\x02") == b"\x7f\x27\x35"            # the recorded key: invalidKey
    assert answer(b"\x31\x01\xff\x00") == b"\x7f\x31\x33"    # erase: securityAccessDenied
    assert answer(b"\x34") == b"\x7f\x34\x33"                # RequestDownload: denied
    for r, a in answers:
        if r[0] in (0x31, 0x34, 0x36, 0x37):
            assert a[0] == 0x7F and a[2] in (0x33, 0x24), (r[:4].hex(), a.hex())
    assert drive.flash_hash() == before, "the replay wrote no image"
    assert drive.wait_up(OPTS) == "2.0.0"
    assert _try_key(OPTS, security.derive_secret(master, _device_id())) == 0   # attempts reset
    print(f"replay row: flash {t_flash:.1f} s, replay {time.monotonic() - t0 - t_flash:.1f} s")


def _device_id() -> bytes:
    with uds_client(OPTS, request_timeout_s=TIMEOUT_S) as c:
        d = security.read_device_id(c)
    assert d is not None
    return d


def test_downgrade_is_refused(drive: Drive, key, master: bytes, fw: dict[str, Path]) -> None:
    t0 = time.monotonic()
    v1 = img_mod.build(fw["1.0.0"].read_bytes(), "1.0.0", key, rollback_counter=0)
    for local in (True, False):
        before = drive.flash_hash()
        with pytest.raises(fe.RollbackRefusedError) as ei:
            flash_image(OPTS, v1, master=master, local_checks=local, request_timeout_s=TIMEOUT_S)
        assert ("local check" in str(ei.value)) == local
        assert drive.flash_hash() == before, "nothing may be erased"
    assert drive.wait_up(OPTS) == "2.0.0"
    print(f"downgrade row: {time.monotonic() - t0:.1f} s")


def _erase_routine(header: bytes, master: bytes) -> bytes:
    """The erase routine with header as option record; its positive or negative answer."""
    with uds_client(OPTS, security.derive_secret(master, _device_id()), TIMEOUT_S) as c:
        c.change_session(3)
        c.change_session(2)
        c.unlock_security_access(1)
        try:
            c.start_routine(protocols.load_uds()["routines"]["erase"], header)
            return b"\x71"
        except uexc.NegativeResponseException as e:
            # the verdict the header check gave, for the assertion's message
            verdict = c.read_data_by_identifier_first(protocols.load_uds()["dids"]["last_verdict"])
            return bytes([0x7F, 0x31, e.response.code, int(verdict)])


def test_image_signed_by_a_revoked_key_is_refused(drive: Drive, master: bytes, work: Path,
                                                  fw: dict[str, Path]) -> None:
    t0 = time.monotonic()
    root = signers.KeyFileSigner(KEYS / "TEST_ONLY_ed25519.key")
    second = signers.KeyFileSigner(KEYS / "TEST_ONLY_second_ed25519.key")
    untrusted = signers.KeyFileSigner(KEYS / "TEST_ONLY_other_ed25519.key")
    v3 = img_mod.build(fw["3.0.0"].read_bytes(), "3.0.0", second, rollback_counter=1)
    header = v3.to_bytes()[:img_mod.header_size()]
    # before: the drive trusts the second key (its erase routine takes the header)
    got = _erase_routine(header, master)
    assert got == b"\x71", (got.hex(), VERDICTS.get(got[-1]))
    upd = keyupdate.make(BOARD, 1, [img_mod.key_id(second.public_key())], root)
    (work / "revoke1.bin").write_bytes(upd)
    out = work / "push.txt"
    assert _hil(["keys", "push", str(work / "revoke1.bin"), "--security-master",
                 str(work / "master"), "-i", "socketcan", "-c", CHANNEL, "--node-id", str(NODE),
                 "--timeout-s", str(TIMEOUT_S)], out) == 0, out.read_text()
    assert "key list seq 1, revoked: " in out.read_text()
    with uds_client(OPTS, request_timeout_s=TIMEOUT_S) as c:
        st = read_keys(c)
    assert st.seq == 1 and st.revoked == [img_mod.key_id(second.public_key())]
    # after: refused by the client and by the drive, before anything is erased
    for local in (True, False):
        before = drive.flash_hash()
        with pytest.raises(fe.RevokedKeyError) as ei:
            flash_image(OPTS, v3, master=master, local_checks=local, request_timeout_s=TIMEOUT_S)
        assert ei.value.exit_code == 17
        assert drive.flash_hash() == before, "nothing may be erased"
    # the key list changes only by a newer update signed by a trusted, unrevoked key
    sid = img_mod.key_id(second.public_key())
    refused = [
        (upd, "not newer"),                                                 # replayed
        (keyupdate.make(BOARD, 2, [], root), "un-revokes"),                 # un-revoke
        (keyupdate.make(BOARD, 2, [sid], second), "revoked"),               # by the revoked key
        (keyupdate.make(BOARD, 2, [img_mod.key_id(root.public_key()), sid], untrusted),
         "does not trust"),                                                 # untrusted signer
        (keyupdate.make(BOARD, 2, [img_mod.key_id(root.public_key()), sid], root),
         "every key"),                                                      # the last key
    ]
    for raw, why in refused:
        with pytest.raises(fe.KeyUpdateRefusedError, match=why):
            push_key_update(OPTS, raw, master=master, request_timeout_s=TIMEOUT_S)
    with uds_client(OPTS, request_timeout_s=TIMEOUT_S) as c:
        assert read_keys(c) == st
    assert drive.wait_up(OPTS) == "2.0.0"
    print(f"revoked-key rows: {time.monotonic() - t0:.1f} s")


def test_seeds_never_repeat_across_resets(drive: Drive) -> None:
    t0 = time.monotonic()
    seeds = [_seed(OPTS)]
    for i in range(4):
        if i % 2 == 0:
            with uds_client(OPTS, request_timeout_s=TIMEOUT_S) as c:
                c.ecu_reset(1)              # the boot stage again, same process
        else:
            drive.power_cut()
            drive.start()
        time.sleep(0.5)
        drive.wait_up(OPTS)
        seeds.append(_seed(OPTS))
    assert len(set(seeds)) == len(seeds), [s.hex() for s in seeds]
    assert all(len(s) == 8 and len(set(s)) > 1 for s in seeds)
    print(f"seed row: {len(seeds)} seeds over 4 resets, {time.monotonic() - t0:.1f} s")


def test_brute_force_hits_the_attempt_limit_and_the_delay_survives_a_power_cut(
        drive: Drive) -> None:
    # last in the module: it leaves the drive in its 10 s delay
    t0 = time.monotonic()
    with uds_client(OPTS, request_timeout_s=TIMEOUT_S) as c:
        c.change_session(3)
        got = []
        for _ in range(3):
            seed = bytes(c.request_seed(1).service_data.seed)
            wrong = bytes(b ^ 0xFF for b in security_key(seed, b"guess"))
            try:
                c.send_key(2, wrong)
                got.append(0)
            except uexc.NegativeResponseException as e:
                got.append(e.response.code)
        assert got == [0x35, 0x35, 0x36]
        with pytest.raises(uexc.NegativeResponseException) as ei:
            c.request_seed(1)
        assert ei.value.response.code == 0x37
    drive.power_cut()
    drive.start()
    drive.wait_up(OPTS)
    with uds_client(OPTS, request_timeout_s=TIMEOUT_S) as c:
        c.change_session(3)
        with pytest.raises(uexc.NegativeResponseException) as ei:
            c.request_seed(1)
        assert ei.value.response.code == 0x37    # the delay restarted at power-up
    print(f"brute-force row: {time.monotonic() - t0:.1f} s")
