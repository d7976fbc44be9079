"""A UDS client on a python-can bus: can-isotp for ISO-TP, udsoncan for the services.

The same code talks to the emulated drive on vcan and to a real drive on can0, PCAN,
Kvaser or slcan: only the python-can interface, channel and bitrate change.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass

import can
import isotp
import udsoncan
import udsoncan.configs
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection

import protocols
from hil import rig
from hil.rig import BusConfig

# The SecurityAccess secret of a drive that was never provisioned: the TEST ONLY one that
# test builds fall back to (FORCEHIL_SECURITY_SECRET). A provisioned drive has its own
# (hil.flash.security); a production build has no fallback.
TEST_SECURITY_SECRET = b"forcehil-TEST-ONLY-security-secret"
SECRET_ENV = "FORCEHIL_SECURITY_SECRET"


@dataclass(frozen=True)
class BusOptions:
    """The bus (python-can's terms, hil.rig) and the drive's node id on it."""

    bus: BusConfig
    node_id: int = 1

    @classmethod
    def socketcan(cls, channel: str, node_id: int = 1) -> BusOptions:
        return cls(BusConfig("socketcan", channel), node_id)


def uds_ids(node_id: int) -> tuple[int, int]:
    """(request id, response id) of a node: the DBC's UDS_REQUEST / UDS_RESPONSE rule."""
    return protocols.frame_id("UDS_REQUEST", node_id), protocols.frame_id("UDS_RESPONSE", node_id)


def security_secret() -> bytes:
    env = os.environ.get(SECRET_ENV)
    return env.encode() if env else TEST_SECURITY_SECRET


def security_key(seed: bytes, secret: bytes) -> bytes:
    """The drive's key: SHA-256(secret + seed), first key_len bytes (protocols/uds.toml)."""
    n = int(protocols.load_uds()["security"]["key_len"])
    return hashlib.sha256(secret + seed).digest()[:n]


class _Ascii(udsoncan.DidCodec):
    def encode(self, string_ascii: str) -> bytes:
        return string_ascii.encode("ascii")

    def decode(self, string_bin: bytes) -> str:
        return string_bin.decode("ascii", errors="replace")

    def __len__(self) -> int:
        raise udsoncan.DidCodec.ReadAllRemainingData


class _Raw(udsoncan.DidCodec):
    """Bytes as they are: a fixed length, or (None) all that remains."""

    def __init__(self, length: int | None) -> None:
        self.length = length

    def encode(self, value: bytes) -> bytes:
        return bytes(value)

    def decode(self, payload: bytes) -> bytes:
        return bytes(payload)

    def __len__(self) -> int:
        if self.length is None:
            raise udsoncan.DidCodec.ReadAllRemainingData
        return self.length


class _Scalar(udsoncan.DidCodec):
    """One struct value (udsoncan's pack strings decode to tuples)."""

    def __init__(self, fmt: str) -> None:
        self.fmt = fmt

    def encode(self, value: float) -> bytes:
        return struct.pack(self.fmt, value)

    def decode(self, payload: bytes) -> float:
        return struct.unpack(self.fmt, payload)[0]

    def __len__(self) -> int:
        return struct.calcsize(self.fmt)


def did_codecs() -> dict[int, object]:
    """Codecs for every data identifier of protocols/ (params: float32 big-endian)."""
    d = protocols.load_uds()["dids"]
    sec = protocols.load_uds()["security"]
    codecs: dict[int, object] = {
        d["sw_version"]: _Ascii(),
        d["active_session"]: _Scalar(">B"),
        d["board_id"]: _Scalar(">I"),
        d["running_slot"]: _Scalar(">B"),
        d["slot_capacity"]: _Scalar(">I"),
        d["rollback_min"]: _Scalar(">I"),
        d["last_verdict"]: _Scalar(">B"),
        d["drive_state"]: _Scalar(">B"),
        d["device_id"]: _Raw(int(sec["device_id_len"])),
        d["provision"]: _Raw(int(sec["device_id_len"]) + int(sec["secret_len"])),
        d["trusted_keys"]: _Raw(None),
        d["revoked_keys"]: _Raw(None),
    }
    for p in protocols.load_params().values():
        codecs[p.did] = _Scalar(">f")
    return codecs


def client_config(secret: bytes, request_timeout_s: float) -> dict:
    cfg = dict(udsoncan.configs.default_client_config)
    timing = protocols.load_uds()["timing"]
    cfg.update({
        "data_identifiers": did_codecs(),
        "security_algo": lambda level, seed, params: security_key(bytes(seed), secret),
        "request_timeout": request_timeout_s,
        "p2_timeout": max(1.0, request_timeout_s / 2),
        # A slow (emulated) machine can miss the server's P2*: keep the larger one.
        "p2_star_timeout": max(timing["p2_star_ms"] / 1000.0, request_timeout_s),
        "use_server_timing": False,
        "server_address_format": 32,
        "server_memorysize_format": 32,
    })
    return cfg


def isotp_params() -> dict:
    pad = int(protocols.load_uds()["addressing"]["padding"])
    return {
        "stmin": 0,
        "blocksize": 0,
        "tx_padding": pad,
        "tx_data_min_length": 8,       # classic 8-byte frames, padded
        "tx_data_length": 8,
        "rx_flowcontrol_timeout": 2000,
        "rx_consecutive_frame_timeout": 2000,
        "max_frame_size": 4095,
        "blocking_send": False,
    }


def open_bus(opts: BusOptions) -> can.BusABC:
    """The bus, taking in only the drive's UDS responses (hil.rig.BusOpenError if it
    cannot be opened)."""
    _, resp = uds_ids(opts.node_id)
    return rig.open_bus(opts.bus, can_filters=[
        {"can_id": resp, "can_mask": 0x7FF, "extended": False}])


@contextlib.contextmanager
def uds_client(opts: BusOptions, secret: bytes | None = None,
               request_timeout_s: float = 5.0) -> Iterator[Client]:
    """An open udsoncan Client to the drive of opts.node_id."""
    req, resp = uds_ids(opts.node_id)
    bus = open_bus(opts)
    try:
        notifier = can.Notifier(bus, [], timeout=0.1)
        try:
            addr = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=req, rxid=resp)
            stack = isotp.NotifierBasedCanStack(bus, notifier, address=addr,
                                                params=isotp_params())
            conn = PythonIsoTpConnection(stack)
            cfg = client_config(secret if secret is not None else security_secret(),
                                request_timeout_s)
            with Client(conn, config=cfg) as client:
                yield client
        finally:
            notifier.stop()
    finally:
        bus.shutdown()


def f32(value: float) -> float:
    """The float32 a parameter DID carries."""
    return struct.unpack(">f", struct.pack(">f", value))[0]
