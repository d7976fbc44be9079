"""Signers: where an Ed25519 private key lives when an image or a key update is signed.

- ``KeyFileSigner``: a key file of ``hil keygen`` (a developer's machine, tests).
- ``CommandSigner``: an external command that gets the message on standard input and
  prints the 64-byte signature (raw, or 128 hex digits): a CI secret store, a cloud KMS
  client, a signing service. The private key never reaches this process.
- ``Pkcs11Signer``: a key object in a PKCS#11 token (an HSM, SoftHSM2), mechanism
  CKM_EDDSA, through python-pkcs11 (``pip install 'forcehil[pkcs11]'``).

Every signer also gives its public key: it makes the key id of the header, and each
signature is verified with it before it is used.
"""

from __future__ import annotations

import os
import shlex
import subprocess
from pathlib import Path
from typing import Protocol

import nacl.exceptions
import nacl.signing

from hil.errors import HilError

SIGN_TIMEOUT_S = 120.0
PIN_ENV = "FORCEHIL_PKCS11_PIN"


class SignerError(HilError):
    """A signer that cannot sign: the message names the signer and what went wrong."""


class Signer(Protocol):
    description: str

    def public_key(self) -> bytes: ...

    def sign(self, message: bytes) -> bytes: ...


def read_hex_key(path: Path, what: str) -> bytes:
    """32 bytes from a hex key file (`#` lines are comments)."""
    try:
        text = path.read_text()
    except OSError as e:
        raise SignerError(f"{path}: cannot read {what}: {e.strerror}") from e
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    try:
        key = bytes.fromhex(lines[0]) if lines else b""
    except ValueError:
        key = b""
    if len(key) != 32:
        raise SignerError(f"{path}: not a {what} (expected 64 hex digits)")
    return key


def verify_signature(signer: Signer, message: bytes, signature: bytes) -> None:
    if len(signature) != 64:
        raise SignerError(f"{signer.description}: returned {len(signature)} bytes, "
                          "an Ed25519 signature has 64")
    try:
        nacl.signing.VerifyKey(signer.public_key()).verify(message, signature)
    except nacl.exceptions.BadSignatureError as e:
        raise SignerError(f"{signer.description}: the signature does not verify with its "
                          "public key (wrong key, or not Ed25519)") from e


class LocalKeySigner:
    def __init__(self, key: nacl.signing.SigningKey, description: str = "signing key") -> None:
        self._key = key
        self.description = description

    def public_key(self) -> bytes:
        return self._key.verify_key.encode()

    def sign(self, message: bytes) -> bytes:
        return self._key.sign(message).signature


class KeyFileSigner(LocalKeySigner):
    def __init__(self, path: Path) -> None:
        super().__init__(nacl.signing.SigningKey(read_hex_key(path, "Ed25519 private key")),
                         f"key file {path}")


class CommandSigner:
    """``cmd`` (a command line, split like a shell would, no shell run) signs stdin."""

    def __init__(self, cmd: str, public_key_file: Path) -> None:
        self.argv = shlex.split(cmd)
        if not self.argv:
            raise SignerError("--signer-cmd: empty command")
        self._pub = read_hex_key(public_key_file, "Ed25519 public key")
        self.description = f"signer command {self.argv[0]!r}"

    def public_key(self) -> bytes:
        return self._pub

    def sign(self, message: bytes) -> bytes:
        try:
            r = subprocess.run(self.argv, input=message, capture_output=True,
                               timeout=SIGN_TIMEOUT_S)
        except FileNotFoundError as e:
            raise SignerError(f"{self.description}: not found") from e
        except subprocess.TimeoutExpired as e:
            raise SignerError(f"{self.description}: no answer within {SIGN_TIMEOUT_S:g} s") from e
        if r.returncode != 0:
            tail = r.stderr.decode(errors="replace").strip().splitlines()[-3:]
            raise SignerError(f"{self.description}: exit status {r.returncode}"
                              + (f": {' / '.join(tail)}" if tail else ""))
        out = r.stdout
        if len(out) == 64:
            return out
        text = out.decode(errors="replace").strip()
        try:
            sig = bytes.fromhex(text)
        except ValueError:
            sig = b""
        if len(sig) != 64:
            raise SignerError(f"{self.description}: printed {len(out)} bytes, expected a "
                              "64-byte signature (raw or 128 hex digits)")
        return sig


class Pkcs11Signer:
    """An Ed25519 key pair in a PKCS#11 token, found by token label and key label."""

    def __init__(self, module: Path, token_label: str, key_label: str,
                 pin_env: str = PIN_ENV) -> None:
        try:
            import pkcs11  # type: ignore[import-not-found]
        except ImportError as e:
            raise SignerError("--pkcs11-module: python-pkcs11 is not installed "
                              "(pip install 'forcehil[pkcs11]')") from e
        self._pkcs11 = pkcs11
        self.description = f"PKCS#11 key {key_label!r} in token {token_label!r}"
        pin = os.environ.get(pin_env)
        if not pin:
            raise SignerError(f"{self.description}: no user PIN (set {pin_env})")
        try:
            lib = pkcs11.lib(str(module))
            token = lib.get_token(token_label=token_label)
        except Exception as e:   # the library's own errors name no input
            raise SignerError(f"--pkcs11-module {module}, token {token_label!r}: {e!r}") from e
        self._token, self._pin, self._label = token, pin, key_label
        self._pub = self._read_public_key()

    def _read_public_key(self) -> bytes:
        p = self._pkcs11
        with self._token.open(user_pin=self._pin) as session:
            try:
                pub = session.get_key(object_class=p.ObjectClass.PUBLIC_KEY,
                                      key_type=p.KeyType.EC_EDWARDS, label=self._label)
            except Exception as e:
                raise SignerError(f"{self.description}: no Ed25519 public key: {e!r}") from e
            point = bytes(pub[p.Attribute.EC_POINT])
        # CKA_EC_POINT is a DER OCTET STRING (04 20 + 32 bytes), or the raw 32 bytes
        if len(point) == 34 and point[0] == 0x04 and point[1] == 32:
            point = point[2:]
        if len(point) != 32:
            raise SignerError(f"{self.description}: EC_POINT of {len(point)} bytes is not "
                              "an Ed25519 public key")
        return point

    def public_key(self) -> bytes:
        return self._pub

    def sign(self, message: bytes) -> bytes:
        p = self._pkcs11
        with self._token.open(user_pin=self._pin) as session:
            try:
                priv = session.get_key(object_class=p.ObjectClass.PRIVATE_KEY,
                                       key_type=p.KeyType.EC_EDWARDS, label=self._label)
                return bytes(priv.sign(message, mechanism=p.Mechanism.EDDSA))
            except Exception as e:
                raise SignerError(f"{self.description}: signing failed: {e!r}") from e
