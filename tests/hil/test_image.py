"""hil.image (header of protocols/image.toml, signing, verification) and the client's
header checks, which run before anything on the drive is erased. Host only."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hil import image as img_mod
from hil.flash import errors as fe
from hil.flash.client import DriveInfo, check_header
from hil.flash.uds import security_key

ROOT = Path(__file__).resolve().parents[2]
KEYS = ROOT / "tests" / "data" / "keys"
KEY = img_mod.load_signing_key(KEYS / "TEST_ONLY_ed25519.key")
PUB = img_mod.load_verify_key(KEYS / "TEST_ONLY_ed25519.pub")
INFO = DriveInfo(version="1.0.0", board_id=img_mod.DEFAULT_BOARD_ID, slot_capacity=520192,
                 rollback_min=2, running_slot=0)


def _ok(checks: list[img_mod.Check]) -> bool:
    return all(c.ok for c in checks)


def test_header_roundtrip_and_layout() -> None:
    img = img_mod.build(b"payload" * 100, "2.1.3", KEY, rollback_counter=7)
    raw = img.to_bytes()
    assert raw[:4] == b"FHIM" and len(raw) == 128 + 700
    back = img_mod.ImageHeader.unpack(raw)
    assert back == img.header and back.version == "2.1.3" and back.rollback_counter == 7
    assert _ok(img_mod.verify(img, PUB, img_mod.DEFAULT_BOARD_ID))


def test_signature_covers_header_and_payload() -> None:
    img = img_mod.build(b"x" * 1000, "2.0.0", KEY, rollback_counter=3)
    bad_payload = img_mod.Image(img.header, b"y" + img.payload[1:])
    assert not _ok(img_mod.verify(bad_payload, PUB))
    h = img_mod.ImageHeader.unpack(img.to_bytes())
    h.rollback_counter = 9                      # header field changed after signing
    assert not any(c.ok for c in img_mod.verify(img_mod.Image(h, img.payload), PUB)
                   if c.name == "signature")
    other = img_mod.load_signing_key(KEYS / "TEST_ONLY_other_ed25519.key")
    signed_other = img_mod.build(b"x" * 1000, "2.0.0", other)
    assert not _ok(img_mod.verify(signed_other, PUB))


@pytest.mark.parametrize("kwargs,payload,cls,code", [
    ({"key": None}, b"p" * 10, fe.UnsignedImageError, 10),
    ({"key": KEY, "board_id": 0x1234}, b"p" * 10, fe.WrongBoardError, 12),
    ({"key": KEY, "rollback_counter": 1}, b"p" * 10, fe.RollbackRefusedError, 13),
    ({"key": KEY}, b"p" * 520192, fe.ImageTooLargeError, 14),
])
def test_local_checks_each_with_its_exit_code(kwargs, payload, cls, code) -> None:
    kw = {"rollback_counter": 2, **kwargs}
    key = kw.pop("key")
    img = img_mod.build(payload, "3.0.0", key, **kw)
    with pytest.raises(cls) as ei:
        check_header(img, INFO)
    assert ei.value.exit_code == code and "local check" in str(ei.value)


def test_good_image_passes_local_checks() -> None:
    check_header(img_mod.build(b"p" * 10, "3.0.0", KEY, rollback_counter=2), INFO)


def test_security_key_is_the_drives() -> None:
    # SHA-256(secret + seed)[0:8], as the firmware's crypto_sodium_key
    import hashlib
    seed = bytes(range(8))
    assert security_key(seed, b"s") == hashlib.sha256(b"s" + seed).digest()[:8]


def test_cli_keygen_build_inspect(tmp_path: Path) -> None:
    def hil(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                              text=True, cwd=ROOT)
    key = tmp_path / "k.key"
    assert hil("keygen", str(key)).returncode == 0
    assert (key.stat().st_mode & 0o777) == 0o600 and Path(f"{key}.pub").exists()
    assert hil("keygen", str(key)).returncode == 2          # exists
    payload = tmp_path / "fw.bin"
    payload.write_bytes(b"\x7fELF" + bytes(500))
    out = tmp_path / "fw.img"
    r = hil("image", "build", str(payload), "-o", str(out), "--version", "2.0.0", "--key", str(key))
    assert r.returncode == 0, r.stderr
    r = hil("image", "inspect", str(out), "--pubkey", f"{key}.pub")
    assert r.returncode == 0 and "ok   signature" in r.stdout
    r = hil("image", "inspect", str(out), "--pubkey", str(KEYS / "TEST_ONLY_ed25519.pub"))
    assert r.returncode == 1 and "FAIL signature" in r.stdout
    raw = bytearray(out.read_bytes())
    raw[-1] ^= 1
    out.write_bytes(bytes(raw))
    r = hil("image", "inspect", str(out))
    assert r.returncode == 1 and "FAIL payload_sha256" in r.stdout
    assert hil("image", "build", str(payload), "-o", str(out), "--version", "2.0").returncode == 2


def test_cli_build_for_a_board_of_boards_toml(tmp_path: Path) -> None:
    """`--board NAME` takes the id from protocols/boards.toml; an unknown name is refused
    with the names there."""
    def hil(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                              text=True, cwd=ROOT)
    payload = tmp_path / "app.bin"
    payload.write_bytes(bytes(range(256)) * 4)
    out = tmp_path / "app.img"
    key = str(KEYS / "TEST_ONLY_ed25519.key")
    r = hil("image", "build", str(payload), "-o", str(out), "--version", "1.2.3", "--key", key,
            "--board", "stm32g474")
    assert r.returncode == 0, r.stderr
    img = img_mod.read(out)
    assert img.header.board_id == 0x46480101 != img_mod.DEFAULT_BOARD_ID
    assert _ok(img_mod.verify(img, PUB, 0x46480101))
    r = hil("image", "build", str(payload), "-o", str(out), "--version", "1.2.3", "--key", key,
            "--board", "stm32f999")
    assert r.returncode == 2 and "stm32f999" in r.stderr and "stm32g474" in r.stderr
