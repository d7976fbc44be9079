"""A UDS client (udsoncan) on ISO-TP: the kernel's CAN_ISOTP socket where the bus is
SocketCAN and the kernel has it, else can-isotp's user-space stack over python-can.

The same code talks to the emulated drive on vcan and to a real drive on can0, PCAN,
Kvaser or slcan: only the python-can interface, channel and bitrate change.
"""

from __future__ import annotations

import binascii
import contextlib
import hashlib
import inspect
import logging
import os
import select
import socket
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Literal

import can
import isotp
import udsoncan
import udsoncan.configs
from udsoncan import Request, Response
from udsoncan.client import Client
from udsoncan.connections import BaseConnection, PythonIsoTpConnection
from udsoncan.exceptions import TimeoutException

import protocols
from hil import rig
from hil.rig import BusConfig

# The SecurityAccess secret of a drive that was never provisioned: the TEST ONLY one that
# test builds fall back to (FORCEHIL_SECURITY_SECRET). A provisioned drive has its own
# (hil.flash.security); a production build has no fallback.
TEST_SECURITY_SECRET = b"forcehil-TEST-ONLY-security-secret"
SECRET_ENV = "FORCEHIL_SECURITY_SECRET"
# auto (default): the kernel's CAN_ISOTP where it can be used; kernel: that or an error;
# user: can-isotp over python-can even on SocketCAN (benchmarks, tests, a kernel bug).
ISOTP_ENV = "FORCEHIL_ISOTP"
IsotpChoice = Literal["auto", "kernel", "user"]
ISOTP_CHOICES: tuple[IsotpChoice, ...] = ("auto", "kernel", "user")
KERNEL = "kernel CAN_ISOTP"
USER = "can-isotp over python-can"
# linux/can/isotp.h: 0 asks for the default 50 us gap, this for none at all.
CAN_ISOTP_FRAME_TXTIME_ZERO = 0xFFFFFFFF


@dataclass(frozen=True)
class BusOptions:
    """The bus (python-can's terms, hil.rig), the drive's node id on it, and which ISO-TP
    stack to use (None: $FORCEHIL_ISOTP, else auto)."""

    bus: BusConfig
    node_id: int = 1
    isotp: IsotpChoice | None = None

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
        # The drive's TransferData block (8194 bytes) goes in an escape first frame.
        "max_frame_size": 65535,
        "blocking_send": False,
    }


# The largest TransferData request (SID + counter + data) sent over can-isotp's
# user-space stack, whatever the drive announces: that stack handles every frame in Python,
# and an 8 KiB block took it past P2 (5 s) on a loaded emulated machine.
USER_MAX_BLOCK_LEN = 2050


@dataclass(frozen=True)
class Transport:
    """The ISO-TP stack a connection uses, and why (shown in the flash report)."""

    name: str              # KERNEL or USER
    channel: str | None    # the SocketCAN interface, for KERNEL
    why: str

    def describe(self) -> str:
        return f"{self.name} ({self.why})"

    def block_len(self, announced: int) -> int:
        """The TransferData request length to send, given the drive's maximum."""
        return announced if self.name == KERNEL else min(announced, USER_MAX_BLOCK_LEN)


def isotp_choice(opts: BusOptions) -> IsotpChoice:
    choice = opts.isotp or os.environ.get(ISOTP_ENV) or "auto"
    if choice not in ISOTP_CHOICES:
        raise rig.BusOpenError(f"{ISOTP_ENV}={choice!r}: not one of {', '.join(ISOTP_CHOICES)}")
    return choice  # type: ignore[return-value]


def _kernel_socket(node_id: int) -> isotp.socket:
    """An unbound CAN_ISOTP socket with our options; OSError if the kernel lacks it.

    Padding to 8 bytes with the protocol's byte (the drive counts a short frame as
    malformed). No gap between consecutive frames (frame_txtime zero): the default 50 us
    is a fixed pause per frame that a virtual bus turns into most of the transfer time,
    while on a real controller the kernel (>= 6.0) sends a CF only after the previous
    one's echo, so the bus paces them. As receiver, BS 0 and STmin 0: the drive's
    answers are short, and a host reads as fast as the bus delivers.
    """
    s = isotp.socket(timeout=0.1)
    try:
        s.set_opts(txpad=int(protocols.load_uds()["addressing"]["padding"]),
                   frame_txtime=CAN_ISOTP_FRAME_TXTIME_ZERO)
        s.set_fc_opts(bs=0, stmin=0)
    except BaseException:
        s.close()
        raise
    return s


def _table_code_names() -> Callable[[int | None], str]:
    """udsoncan names the response code of every response by inspect.getmembers of its
    class: half the Python time of a TransferData round trip (~100 us natively, ms under
    emulation). The same names, from a table built once in the order it searches.
    Returns udsoncan's own, replaced."""
    code = udsoncan.Response.Code
    original = code.get_name
    names: dict[int, str] = {}
    for name, value in inspect.getmembers(code):
        if isinstance(value, int):
            names.setdefault(value, name)

    def get_name(cls: type, given_id: int | None) -> str:
        return "" if given_id is None else names.get(given_id, str(given_id))

    code.get_name = classmethod(get_name)  # type: ignore[method-assign,assignment]
    return original


# the tests compare the table with it: a udsoncan that names codes otherwise fails them
UDSONCAN_CODE_NAME = _table_code_names()


class KernelConnection(BaseConnection):
    """udsoncan's IsoTPSocketConnection without its receive thread and eager logging.

    The requesting thread reads the response itself: one wake-up per response, not two
    (socket to thread to queue), and udsoncan hex-formats each payload for its debug log
    even when that is off (16 KiB of text per 8 KiB TransferData block). Under emulation
    both were a large part of a block's round trip.
    """

    RX_MAX = 65535   # the longest PDU this client reads (ISO-TP FF escape)

    def __init__(self, channel: str, address: isotp.Address, tpsock: isotp.socket) -> None:
        super().__init__(f"kernel CAN_ISOTP {channel}")
        self.channel, self.address, self.tpsock = channel, address, tpsock

    def open(self) -> KernelConnection:
        self.tpsock.bind(self.channel, self.address)
        return self

    def close(self) -> None:
        self.tpsock.close()

    def is_open(self) -> bool:
        return bool(self.tpsock.bound)

    def send(self, data: bytes | Request | Response, timeout: float | None = None) -> None:
        self.check_connection_opened()
        payload = data.get_payload() if isinstance(data, (Request, Response)) else data
        if self.logger.isEnabledFor(logging.DEBUG):
            self.logger.debug("Sending %d bytes : [%s]", len(payload),
                              binascii.hexlify(payload).decode("ascii"))
        self.tpsock.send(payload)

    def specific_send(self, payload: bytes, timeout: float | None = None) -> None:
        self.tpsock.send(payload)

    def specific_wait_frame(self, timeout: float | None = None) -> bytes | None:
        self.tpsock.settimeout(timeout)
        try:
            return self.tpsock.recv(self.RX_MAX)
        except TimeoutError as e:
            raise TimeoutException(f"no ISO-TP PDU within {timeout} s") from e
        except OSError as e:   # a reception the kernel broke off (ECOMM, EILSEQ): no answer
            raise TimeoutException(f"no complete ISO-TP PDU: {rig.describe_error(e)}") from e

    def empty_rxqueue(self) -> None:
        while select.select([self.tpsock.fileno()], [], [], 0)[0]:
            self.tpsock.recv(self.RX_MAX)


def _address(node_id: int) -> isotp.Address:
    req, resp = uds_ids(node_id)
    return isotp.Address(isotp.AddressingMode.Normal_11bits, txid=req, rxid=resp)


def choose_transport(opts: BusOptions) -> Transport:
    """KERNEL for a classic SocketCAN bus whose kernel has CAN_ISOTP (probed by opening
    and binding one), unless forced to USER; USER otherwise. BusOpenError if KERNEL was
    forced and cannot be had."""
    choice = isotp_choice(opts)
    if choice == "user":
        return Transport(USER, None, f"{ISOTP_ENV} or --isotp asked for it")
    try:
        r = opts.bus.resolved()
    except Exception:   # unreadable configuration: rig.open_bus says what is wrong
        r = {}
    channel = r.get("channel")
    if r.get("interface") != "socketcan" or not isinstance(channel, str) or r.get("fd"):
        why = f"the bus is {opts.bus.describe()}, not classic SocketCAN"
    elif not hasattr(socket, "CAN_ISOTP"):
        why = "this Python has no socket.CAN_ISOTP"
    else:
        try:
            s = _kernel_socket(opts.node_id)
            try:
                s.bind(channel, _address(opts.node_id))
            finally:
                s.close()
            return Transport(KERNEL, channel, f"on {channel}")
        except OSError as e:
            why = f"no CAN_ISOTP socket on {channel}: {rig.describe_error(e)}"
    if choice == "kernel":
        raise rig.BusOpenError(f"kernel CAN_ISOTP asked for, but {why}")
    return Transport(USER, None, why)


def open_bus(opts: BusOptions) -> can.BusABC:
    """The bus, taking in only the drive's UDS responses (hil.rig.BusOpenError if it
    cannot be opened)."""
    _, resp = uds_ids(opts.node_id)
    return rig.open_bus(opts.bus, can_filters=[
        {"can_id": resp, "can_mask": 0x7FF, "extended": False}])


@contextlib.contextmanager
def _connection(opts: BusOptions, transport: Transport) -> Iterator[BaseConnection]:
    addr = _address(opts.node_id)
    if transport.name == KERNEL and transport.channel is not None:
        try:
            sock = _kernel_socket(opts.node_id)
        except OSError as e:
            raise rig.BusOpenError(f"cannot open CAN bus {opts.bus.describe()} (CAN_ISOTP): "
                                   f"{rig.describe_error(e)}") from e
        conn = KernelConnection(transport.channel, addr, sock)
        try:
            conn.open()   # binds here, where a failure gets its message; Client finds it open
        except OSError as e:
            sock.close()
            raise rig.BusOpenError(f"cannot open CAN bus {opts.bus.describe()} (CAN_ISOTP): "
                                   f"{rig.describe_error(e)}") from e
        try:
            yield conn
        finally:
            conn.close()
        return
    bus = open_bus(opts)
    try:
        notifier = can.Notifier(bus, [], timeout=0.1)
        try:
            stack = isotp.NotifierBasedCanStack(bus, notifier, address=addr,
                                                params=isotp_params())
            yield PythonIsoTpConnection(stack)
        finally:
            notifier.stop()
    finally:
        bus.shutdown()


@contextlib.contextmanager
def uds_client(opts: BusOptions, secret: bytes | None = None,
               request_timeout_s: float = 5.0,
               transport: Transport | None = None) -> Iterator[Client]:
    """An open udsoncan Client to the drive of opts.node_id, over transport (default:
    choose_transport(opts))."""
    t = transport if transport is not None else choose_transport(opts)
    with _connection(opts, t) as conn:
        cfg = client_config(secret if secret is not None else security_secret(),
                            request_timeout_s)
        with Client(conn, config=cfg) as client:
            yield client


def f32(value: float) -> float:
    """The float32 a parameter DID carries."""
    return struct.unpack(">f", struct.pack(">f", value))[0]
