"""Per-device SecurityAccess secrets, provisioning, and the drive's key list over UDS.

Each drive holds its own 32-byte secret, written once by ``hil provision`` into a
protected flash sector with a 16-byte device id, and never readable back. The tester
does not keep a list of secrets: a drive's secret is HMAC-SHA256(master, label + device
id), so one master secret (a file in a CI secret store, or an HSM) unlocks the drives it
provisioned and no two drives share a secret. A drive that was never provisioned
answers SecurityAccess only in a test build (with the TEST secret); a production build
refuses it.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets as _secrets
from dataclasses import dataclass
from pathlib import Path

import udsoncan.exceptions as uexc

import protocols
from hil.flash import errors as fe
from hil.flash.uds import BusOptions, security_key, uds_client

MASTER_ENV = "FORCEHIL_SECURITY_MASTER_FILE"
LABEL = b"forcehil SecurityAccess v1\0"
UDS = protocols.load_uds()
DID = UDS["dids"]
SECRET_LEN = int(UDS["security"]["secret_len"])
DEVICE_ID_LEN = int(UDS["security"]["device_id_len"])


def derive_secret(master: bytes, device_id: bytes) -> bytes:
    """The secret of the drive with this device id."""
    return hmac.new(master, LABEL + device_id, hashlib.sha256).digest()[:SECRET_LEN]


def master_keygen(out: Path, force: bool = False) -> Path:
    """A new master secret (hex, mode 0600)."""
    if out.exists() and not force:
        raise fe.FlashError(f"{out}: exists (pass --force to overwrite)")
    fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write("# forcehil SecurityAccess master secret. Keep it out of any repository.\n")
        f.write(_secrets.token_bytes(32).hex() + "\n")
    return out


def load_master(path: Path | None) -> bytes | None:
    """The master secret of path, else of $FORCEHIL_SECURITY_MASTER_FILE, else None."""
    if path is None:
        env = os.environ.get(MASTER_ENV)
        if not env:
            return None
        path = Path(env)
    try:
        text = path.read_text()
    except OSError as e:
        raise fe.FlashError(f"{path}: cannot read the security master secret: {e.strerror}") from e
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    try:
        key = bytes.fromhex(lines[0]) if lines else b""
    except ValueError:
        key = b""
    if len(key) < 16:
        raise fe.FlashError(f"{path}: not a security master secret (expected at least 32 hex "
                            "digits; hil keygen --security-master writes one)")
    return key


def read_device_id(client) -> bytes | None:  # udsoncan Client
    """The drive's device id, None if it was never provisioned (NRC 0x22)."""
    try:
        return bytes(client.read_data_by_identifier_first(DID["device_id"]))
    except uexc.NegativeResponseException as e:
        if e.response.code in (0x22, 0x31):
            return None
        raise


def secret_for(device_id: bytes | None, master: bytes | None, where: str) -> bytes | None:
    """The secret to unlock a drive: derived when it is provisioned, None (the test
    build's TEST secret) when it is not."""
    if device_id is None:
        return None
    if master is None:
        raise fe.SecurityDeniedError(
            f"{where}: the drive is provisioned (device id {device_id.hex()}): give its "
            f"master secret (--security-master FILE or ${MASTER_ENV})")
    return derive_secret(master, device_id)


@dataclass
class Provisioned:
    device_id: bytes


def provision(opts: BusOptions, master: bytes, device_id: bytes | None = None,
              request_timeout_s: float = 5.0) -> Provisioned:
    """Write a new device id and its derived secret into the drive (once), then prove
    that the secret unlocks it. Raises FlashError."""
    dev = device_id if device_id is not None else _secrets.token_bytes(DEVICE_ID_LEN)
    if len(dev) != DEVICE_ID_LEN:
        raise fe.FlashError(f"--device-id: {len(dev)} bytes, a device id has {DEVICE_ID_LEN}")
    secret = derive_secret(master, dev)
    with uds_client(opts, request_timeout_s=request_timeout_s) as c:
        try:
            old = read_device_id(c)
        except Exception as e:
            raise fe.NoResponseError(f"provision: reading the device id: {e}") from e
        if old is not None:
            raise fe.NegativeResponseError(
                f"provision: the drive is already provisioned (device id {old.hex()}); a "
                "secret is written once", 0x22)
        try:
            c.change_session(3)
            c.write_data_by_identifier(DID["provision"], dev + secret)
        except uexc.NegativeResponseException as e:
            raise fe.NegativeResponseError(
                f"provision: WriteDataByIdentifier 0x{DID['provision']:04X}: negative "
                f"response 0x{e.response.code:02X} ({e.response.code_name})",
                e.response.code) from e
        except Exception as e:
            raise fe.NoResponseError(f"provision: {e}") from e
        got = read_device_id(c)
        if got != dev:
            raise fe.ProgrammingFailureError(f"provision: the drive reports device id "
                                             f"{got.hex() if got else None}, not {dev.hex()}")
        try:
            c.set_config("security_algo",
                         lambda level, seed, params: security_key(bytes(seed), secret))
            c.unlock_security_access(int(UDS["security"]["level"]))
        except Exception as e:
            raise fe.SecurityDeniedError(f"provision: the new secret does not unlock the "
                                         f"drive: {e}") from e
        c.change_session(1)
    return Provisioned(dev)
