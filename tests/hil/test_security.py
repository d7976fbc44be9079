"""hil.flash.security and the client's key checks without a bus: per-device secrets
derived from one master, bad master files named, the local refusal of untrusted and
revoked signing keys (the drive's own refusals: test_flash_attacks.py, test_boot.c)."""

from __future__ import annotations

import hashlib
import hmac
from pathlib import Path

import pytest

from hil import image as img_mod
from hil.flash import errors as fe
from hil.flash import security
from hil.flash.client import DriveInfo, check_header

KEYS = Path(__file__).resolve().parents[2] / "tests" / "data" / "keys"


def test_each_device_gets_its_own_secret(tmp_path: Path) -> None:
    m = security.master_keygen(tmp_path / "m")
    assert (m.stat().st_mode & 0o777) == 0o600
    master = security.load_master(m)
    assert master is not None and len(master) == 32
    ids = [bytes([i]) * 16 for i in range(50)]
    secrets = {security.derive_secret(master, d) for d in ids}
    assert len(secrets) == len(ids)
    d = ids[3]
    assert security.derive_secret(master, d) == hmac.new(
        master, security.LABEL + d, hashlib.sha256).digest()
    other = security.load_master(security.master_keygen(tmp_path / "m2"))
    assert other is not None and security.derive_secret(other, d) != security.derive_secret(
        master, d)
    with pytest.raises(fe.FlashError, match="exists"):
        security.master_keygen(m)


def test_bad_master_file_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    bad.write_text("# nothing\nzz\n")
    with pytest.raises(fe.FlashError, match=rf"{bad}: not a security master secret"):
        security.load_master(bad)
    with pytest.raises(fe.FlashError, match="cannot read"):
        security.load_master(tmp_path / "missing")


def test_a_provisioned_drive_needs_the_master() -> None:
    with pytest.raises(fe.SecurityDeniedError, match=r"provisioned .*--security-master"):
        security.secret_for(b"\x01" * 16, None, "SecurityAccess")
    assert security.secret_for(None, None, "x") is None   # unprovisioned: the TEST secret


def test_local_check_refuses_untrusted_and_revoked_keys() -> None:
    key = img_mod.load_signing_key(KEYS / "TEST_ONLY_ed25519.key")
    kid = img_mod.key_id(key.verify_key.encode())
    img = img_mod.build(b"p" * 100, "2.0.0", key, rollback_counter=1)
    info = DriveInfo(version="1.0.0", board_id=img_mod.DEFAULT_BOARD_ID, slot_capacity=520192,
                     rollback_min=0, running_slot=0, trusted_keys=[kid, 7], revoked_keys=[])
    check_header(img, info)
    info.trusted_keys = [7]
    with pytest.raises(fe.UnknownKeyError, match=f"0x{kid:08X}") as ei:
        check_header(img, info)
    assert ei.value.exit_code == 16
    info.trusted_keys, info.revoked_keys = [kid, 7], [kid]
    with pytest.raises(fe.RevokedKeyError) as ei2:
        check_header(img, info)
    assert ei2.value.exit_code == 17
