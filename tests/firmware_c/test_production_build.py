"""Production builds (FORCEHIL_PRODUCTION, firmware_c/cmake/trusted_keys.cmake): configuring
with a TEST key or without a key fails with a message; a production image has no TEST
secret, key or hook in it, and its boot stage refuses a TEST-signed image that the test
build boots.

The boot stages run without a bus: they verify and choose a slot before they open CAN, and
say what they chose on stderr. The flash file is made the way the boot code lays it out
(port/linux/boot_stage.h, boot/boot.c): slot A holds the image, its trailer a BOOTABLE
record.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from hil import image as img_mod

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "firmware_c"
KEYS = ROOT / "tests" / "data" / "keys"
TEST_SECRET = b"forcehil-TEST-ONLY-security-secret"


def _configure(build: Path, *args: str) -> subprocess.CompletedProcess[str]:
    r = subprocess.run(["cmake", "-S", str(SRC), "-B", str(build),
                        "-DCMAKE_BUILD_TYPE=Release", "-DFORCEHIL_PRODUCTION=ON", *args],
                       capture_output=True, text=True)
    r.stderr = " ".join(r.stderr.split())   # cmake wraps its messages
    return r


def test_production_configure_refuses_test_keys_and_no_key(tmp_path: Path) -> None:
    r = _configure(tmp_path / "nokey")
    assert r.returncode != 0
    assert "FORCEHIL_PRODUCTION: no trusted key" in r.stderr
    for name in ("TEST_ONLY_ed25519.pub", "TEST_ONLY_other_ed25519.pub"):
        r = _configure(tmp_path / name, f"-DFORCEHIL_PUBKEY_FILES={KEYS / name}")
        assert r.returncode != 0
        assert "is a TEST key" in r.stderr and name in r.stderr
    # a copy of the TEST key under another name, beside a real key: refused by value
    copy = tmp_path / "release.pub"
    shutil.copy(KEYS / "TEST_ONLY_ed25519.pub", copy)
    _, real = img_mod.keygen(tmp_path / "real.key")
    r = _configure(tmp_path / "copy", f"-DFORCEHIL_PUBKEY_FILES={real};{copy}")
    assert r.returncode != 0 and "is a TEST key" in r.stderr and str(copy) in r.stderr


def _defines(path: Path) -> dict[str, str]:
    return dict(re.findall(r"#define (\w+) \(?([^/\n]*?)\)?\s*(?:/\*.*)?$", path.read_text(),
                           re.M))


def _flash_with(image: bytes, path: Path) -> None:
    """A Linux-board flash file: slot A holds image and is marked BOOTABLE (gen 1)."""
    bs = _defines(SRC / "port" / "linux" / "boot_stage.h")
    meta_sectors = int(_defines(SRC / "boot" / "boot.h")["BOOT_META_SECTORS"].rstrip("u"))
    sector = int(bs["BOARD_SECTOR_SIZE"].rstrip("u"))
    slot_size = 512 * 1024
    assert bs["BOARD_SLOT_SIZE"] == "512u * 1024u"
    slot_a = meta_sectors * sector
    mem = bytearray(b"\xff" * (slot_a + slot_size))
    mem[slot_a:slot_a + len(image)] = image
    trailer = slot_a + slot_size - sector
    mem[trailer:trailer + 8] = b"BOOT" + (1).to_bytes(2, "little") + (0xFFFE).to_bytes(2, "little")
    path.write_bytes(bytes(mem))


def _boot(exe: Path, flash: Path) -> str:
    r = subprocess.run([str(exe), "--channel", "fh-no-such-can0", "--flash", str(flash)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr   # no such interface: after the boot decision
    return r.stderr


@pytest.fixture(scope="module")
def production_fw(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("prod")
    _, pub = img_mod.keygen(d / "release.key")
    build = d / "build"
    r = _configure(build, f"-DFORCEHIL_PUBKEY_FILES={pub}")
    assert r.returncode == 0, r.stderr
    assert "PRODUCTION build, 1 trusted key(s)" in r.stdout
    r = subprocess.run(["cmake", "--build", str(build), "--target", "forcehil-fw", "-j2"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return build / "forcehil-fw"


def test_production_image_has_no_test_secret_key_or_hook(production_fw: Path,
                                                         firmware_exe: Path) -> None:
    test_pub = img_mod.load_verify_key(KEYS / "TEST_ONLY_ed25519.pub").encode()
    for exe, present in ((firmware_exe, True), (production_fw, False)):
        blob = exe.read_bytes()
        assert (TEST_SECRET in blob) is present, exe
        assert (b"FORCEHIL_TEST_FAIL_SELFTEST" in blob) is present, exe
        assert (test_pub in blob) is present, exe


def test_production_boot_stage_refuses_test_signed_images(production_fw: Path,
                                                          firmware_exe: Path,
                                                          tmp_path: Path) -> None:
    payload = firmware_exe.read_bytes()
    for key in ("TEST_ONLY_ed25519.key", "TEST_ONLY_other_ed25519.key"):
        img = img_mod.build(payload, "7.0.0", img_mod.load_signing_key(KEYS / key))
        flash = tmp_path / f"{key}.flash"
        _flash_with(img.to_bytes(), flash)
        prod = _boot(production_fw, flash)
        assert "no bootable slot, running the built-in image" in prod, prod
        if key == "TEST_ONLY_ed25519.key":   # the test build trusts this one and boots it
            _flash_with(img.to_bytes(), flash)
            assert "boot: slot A, version 7.0.0 (trial)" in _boot(firmware_exe, flash)
