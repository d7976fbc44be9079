"""Signing through a signer (hil.image.signers): key file, external command; the key id
in the header; a signer that answers with a wrong signature is refused here."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hil import image as img_mod
from hil.image import signers

ROOT = Path(__file__).resolve().parents[2]
KEYS = ROOT / "tests" / "data" / "keys"
SIGNER = Path(__file__).parent / "data" / "env_signer.py"
PUB = img_mod.load_verify_key(KEYS / "TEST_ONLY_ed25519.pub")


def _hil(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    import os
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, cwd=ROOT, env={**os.environ, **(env or {})})


def test_key_id_is_sha256_of_the_public_key() -> None:
    import hashlib
    pk = PUB.encode()
    assert img_mod.key_id(pk) == int.from_bytes(hashlib.sha256(pk).digest()[:4], "little")
    other = img_mod.load_verify_key(KEYS / "TEST_ONLY_other_ed25519.pub").encode()
    assert img_mod.key_id(pk) != img_mod.key_id(other)


def test_command_signer_signs_like_the_key_file(tmp_path: Path) -> None:
    env_key = {"SIGNER_KEY_FILE": str(KEYS / "TEST_ONLY_ed25519.key")}
    unsigned = tmp_path / "fw.img"
    r = _hil("image", "build", str(SIGNER), "-o", str(unsigned), "--version", "1.2.3",
             "--unsigned")
    assert r.returncode == 0, r.stderr
    by_cmd, by_file = tmp_path / "cmd.img", tmp_path / "file.img"
    r = _hil("image", "sign", str(unsigned), "-o", str(by_cmd), "--signer-cmd",
             f"{sys.executable} {SIGNER}", "--pubkey", str(KEYS / "TEST_ONLY_ed25519.pub"),
             env=env_key)
    assert r.returncode == 0, r.stderr
    assert f"key 0x{img_mod.key_id(PUB.encode()):08X}" in r.stdout
    r = _hil("image", "sign", str(unsigned), "-o", str(by_file), "--key",
             str(KEYS / "TEST_ONLY_ed25519.key"))
    assert r.returncode == 0, r.stderr
    # Ed25519 is deterministic: the same key gives the same image either way
    assert by_cmd.read_bytes() == by_file.read_bytes()
    img = img_mod.read(by_cmd)
    assert all(c.ok for c in img_mod.verify(img, PUB))
    r = _hil("image", "inspect", str(by_cmd), "--pubkey",
             str(KEYS / "TEST_ONLY_other_ed25519.pub"))
    assert r.returncode == 1 and "signed by key" in r.stdout


def test_command_signer_errors_name_the_command(tmp_path: Path) -> None:
    img = img_mod.build(b"p" * 100, "1.0.0", None)
    env_wrong = {"SIGNER_KEY_FILE": str(KEYS / "TEST_ONLY_other_ed25519.key")}
    import os
    os.environ.update(env_wrong)
    try:
        s = signers.CommandSigner(f"{sys.executable} {SIGNER}", KEYS / "TEST_ONLY_ed25519.pub")
        with pytest.raises(signers.SignerError, match="does not verify with its public key"):
            img_mod.sign(img, s)
    finally:
        del os.environ["SIGNER_KEY_FILE"]
    with pytest.raises(signers.SignerError, match=r"exit status 3: boom"):
        img_mod.sign(img, signers.CommandSigner(
            f"{sys.executable} -c \"import sys; sys.stderr.write('boom'); sys.exit(3)\"",
            KEYS / "TEST_ONLY_ed25519.pub"))
    with pytest.raises(signers.SignerError, match="expected a 64-byte signature"):
        img_mod.sign(img, signers.CommandSigner(f"{sys.executable} -c \"print('ab')\"",
                                                KEYS / "TEST_ONLY_ed25519.pub"))
    with pytest.raises(signers.SignerError, match="not found"):
        img_mod.sign(img, signers.CommandSigner("no-such-signer-xyz",
                                                KEYS / "TEST_ONLY_ed25519.pub"))
    assert not img.header.signed   # nothing half-signed is left behind
    r = _hil("image", "sign", str(tmp_path / "x.img"), "--signer-cmd", "true")
    assert r.returncode == 2 and "--signer-cmd needs --pubkey" in r.stderr


SOFTHSM = Path("/usr/lib/softhsm/libsofthsm2.so")


def test_pkcs11_signer_with_softhsm2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A key pair made inside a SoftHSM2 token (the private key never leaves it) signs an
    image through `hil image sign --pkcs11-module`; the signature verifies with the public
    key the token reports, and the header names that key's id."""
    import pkcs11
    from pkcs11.util.ec import encode_named_curve_parameters

    assert SOFTHSM.exists(), "softhsm2 is a system package of the project (install-system-deps)"
    (tmp_path / "tokens").mkdir()
    conf = tmp_path / "softhsm2.conf"
    conf.write_text(f"directories.tokendir = {tmp_path / 'tokens'}\nobjectstore.backend = file\n"
                    "log.level = ERROR\n")
    env = {"SOFTHSM2_CONF": str(conf), "FORCEHIL_PKCS11_PIN": "1234"}
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    r = subprocess.run(["softhsm2-util", "--init-token", "--free", "--label", "release",
                        "--pin", "1234", "--so-pin", "5678"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    token = pkcs11.lib(str(SOFTHSM)).get_token(token_label="release")
    with token.open(user_pin="1234", rw=True) as s:
        ed25519 = s.create_domain_parameters(pkcs11.KeyType.EC_EDWARDS, {
            pkcs11.Attribute.EC_PARAMS: encode_named_curve_parameters("1.3.101.112")},
            local=True)
        ed25519.generate_keypair(mechanism=pkcs11.Mechanism.EC_EDWARDS_KEY_PAIR_GEN,
                                 store=True, label="fw-signing")
    unsigned = tmp_path / "fw.img"
    unsigned.write_bytes(img_mod.build(b"payload" * 100, "4.5.6", None).to_bytes())
    r = _hil("image", "sign", str(unsigned), "--pkcs11-module", str(SOFTHSM),
             "--pkcs11-token", "release", "--pkcs11-key", "fw-signing", env=env)
    assert r.returncode == 0, r.stderr
    signer = signers.Pkcs11Signer(SOFTHSM, "release", "fw-signing")
    img = img_mod.read(unsigned)
    assert img.header.key_id == img_mod.key_id(signer.public_key())
    import nacl.signing
    nacl.signing.VerifyKey(signer.public_key()).verify(img.signed_message(), img.header.signature)
    # a wrong key label is an error naming it
    r = _hil("image", "sign", str(unsigned), "--pkcs11-module", str(SOFTHSM),
             "--pkcs11-token", "release", "--pkcs11-key", "no-such-key", env=env)
    assert r.returncode == 2 and "'no-such-key'" in r.stderr


def _vectors() -> dict[str, bytes]:
    out = {}
    for line in (ROOT / "protocols" / "vectors" / "security.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, hexbytes = line.split()
            out[name] = bytes.fromhex(hexbytes)
    return out


def test_shared_vectors_key_update_and_image() -> None:
    """Byte for byte what firmware_c/boot/test/test_boot.c takes (test_shared_vectors)."""
    from hil.image import keyupdate
    v = _vectors()
    root = signers.KeyFileSigner(KEYS / "TEST_ONLY_ed25519.key")
    second = img_mod.load_verify_key(KEYS / "TEST_ONLY_second_ed25519.pub").encode()
    assert keyupdate.make(img_mod.DEFAULT_BOARD_ID, 7, [img_mod.key_id(second)], root) == \
        v["key_update"]
    parsed = keyupdate.KeyUpdate.unpack(v["key_update"])
    assert parsed.seq == 7 and parsed.revoked == [img_mod.key_id(second)]
    assert keyupdate.verify(v["key_update"], root.public_key())
    img = img_mod.build(bytes(range(256)) * 4, "1.2.3",
                        img_mod.load_signing_key(KEYS / "TEST_ONLY_ed25519.key"),
                        rollback_counter=5)
    assert img.to_bytes() == v["image"]
