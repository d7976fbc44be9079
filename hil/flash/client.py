"""Flash an image into a drive over UDS, step by step, and prove it runs afterwards.

Steps: identify (read the drive's board id, slot capacity, anti-rollback counter and
version), check the header against them (nothing is erased for an image the header
already condemns), extended then programming session, SecurityAccess, erase routine
(the drive re-checks the header), RequestDownload, TransferData blocks,
RequestTransferExit, checkMemory (hash and signature on the drive),
checkDependencies (marks it bootable), ECUReset, then wait until the drive reports
the new version.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NoReturn

import udsoncan
import udsoncan.exceptions as uexc
from udsoncan import MemoryLocation
from udsoncan.common.dids import DataIdentifier  # noqa: F401  (udsoncan's DID names)

import protocols
from hil import image as img_mod
from hil.flash import errors as fe
from hil.flash import security
from hil.flash.uds import BusOptions, Transport, choose_transport, security_key, uds_client

Progress = Callable[[int, int, int, int], None]   # (block, blocks, bytes, total)

UDS = protocols.load_uds()
DID = UDS["dids"]
RID = UDS["routines"]
VERDICTS = {v: k for k, v in UDS["verdicts"].items()}
TRANSFER_RETRIES = 3

_VERDICT_ERROR: dict[str, type[fe.FlashError]] = {
    "bad_magic": fe.CorruptImageError,
    "bad_header_version": fe.CorruptImageError,
    "wrong_board": fe.WrongBoardError,
    "too_large": fe.ImageTooLargeError,
    "rollback": fe.RollbackRefusedError,
    "unsigned": fe.UnsignedImageError,
    "bad_hash": fe.CorruptImageError,
    "bad_signature": fe.BadSignatureError,
    "flash_error": fe.ProgrammingFailureError,
    "incomplete": fe.CorruptImageError,
    "unknown_key": fe.UnknownKeyError,
    "revoked_key": fe.RevokedKeyError,
}
_VERDICT_TEXT = {
    "bad_magic": "not a forcehil image (bad magic)",
    "bad_header_version": "unsupported image header version",
    "wrong_board": "built for another board",
    "too_large": "larger than a flash slot",
    "rollback": "anti-rollback counter older than the drive's",
    "unsigned": "unsigned",
    "bad_hash": "payload does not match its SHA-256 (modified after signing?)",
    "bad_signature": "signature does not verify with the drive's key",
    "flash_error": "flash read error on the drive",
    "incomplete": "incomplete",
    "unknown_key": "signed by a key the drive does not trust",
    "revoked_key": "signed by a key the drive has revoked",
    "stale_update": "not newer than the drive's key list, or un-revokes a key",
    "last_key": "would revoke every key the drive trusts",
}


@dataclass
class DriveInfo:
    version: str
    board_id: int
    slot_capacity: int
    rollback_min: int
    running_slot: int
    trusted_keys: list[int] | None = None   # key ids; None: the drive does not say
    revoked_keys: list[int] | None = None
    key_seq: int = 0


@dataclass
class KeyState:
    trusted: list[int]
    seq: int
    revoked: list[int]


def read_keys(client: udsoncan.client.Client) -> KeyState:
    """The drive's trusted key ids and the revocation list in force."""
    try:
        t = bytes(client.read_data_by_identifier_first(DID["trusted_keys"]))
        r = bytes(client.read_data_by_identifier_first(DID["revoked_keys"]))
    except Exception as e:
        _fail("identify (ReadDataByIdentifier keys)", e)
    return KeyState([int.from_bytes(t[i:i + 4], "big") for i in range(0, len(t), 4)],
                    int.from_bytes(r[:4], "big"),
                    [int.from_bytes(r[i:i + 4], "big") for i in range(4, len(r), 4)])


@dataclass
class FlashReport:
    old: DriveInfo
    new: DriveInfo
    image_bytes: int
    blocks: int
    block_len: int
    transfer_s: float
    total_s: float
    steps_s: dict[str, float] = field(default_factory=dict)
    transport: str = ""    # the ISO-TP stack and why (hil.flash.uds.Transport.describe)


def verdict_error(name: str, where: str) -> fe.FlashError:
    cls = _VERDICT_ERROR.get(name, fe.ImageRejectedError)
    return cls(f"{where}: image refused: {_VERDICT_TEXT.get(name, name)}")


def _fail(step: str, e: Exception, block: int | None = None) -> NoReturn:
    where = step if block is None else f"{step}, block {block}"
    if isinstance(e, uexc.NegativeResponseException):
        code = e.response.code
        name = e.response.code_name
        msg = f"{where}: drive answered negative response 0x{code:02X} ({name})"
        if code == 0x72:
            raise fe.ProgrammingFailureError(msg) from e
        if code in (0x33, 0x35, 0x36, 0x37):
            raise fe.SecurityDeniedError(msg) from e
        raise fe.NegativeResponseError(msg, code) from e
    if isinstance(e, uexc.TimeoutException):
        raise fe.NoResponseError(f"{where}: no answer from the drive ({e})") from e
    if isinstance(e, (uexc.InvalidResponseException, uexc.UnexpectedResponseException)):
        raise fe.NegativeResponseError(f"{where}: malformed or unexpected response ({e})", 0) from e
    raise fe.FlashError(f"{where}: {e}") from e


def read_info(client: udsoncan.client.Client, with_keys: bool = False) -> DriveInfo:
    try:
        # The version is variable length: it can only be the last DID of a request.
        r = client.read_data_by_identifier([DID["board_id"], DID["slot_capacity"],
                                            DID["rollback_min"], DID["running_slot"],
                                            DID["sw_version"]])
    except Exception as e:
        _fail("identify (ReadDataByIdentifier)", e)
    v = r.service_data.values
    info = DriveInfo(version=v[DID["sw_version"]], board_id=v[DID["board_id"]],
                     slot_capacity=v[DID["slot_capacity"]], rollback_min=v[DID["rollback_min"]],
                     running_slot=v[DID["running_slot"]])
    if with_keys:
        k = read_keys(client)
        info.trusted_keys, info.revoked_keys, info.key_seq = k.trusted, k.revoked, k.seq
    return info


def check_header(image: img_mod.Image, info: DriveInfo) -> None:
    """What the header alone tells, before anything is erased. Raises ImageRejectedError."""
    h = image.header
    lay = img_mod.layout()["header"]
    if h.magic != lay["magic"]:
        raise verdict_error("bad_magic", "local check")
    if h.header_version != lay["version"] or h.header_size != lay["size"]:
        raise verdict_error("bad_header_version", "local check")
    if h.payload_len != len(image.payload):
        raise fe.CorruptImageError(f"local check: header says {h.payload_len} payload bytes, "
                              f"the file has {len(image.payload)}")
    if not h.signed:
        raise verdict_error("unsigned", "local check")
    if h.board_id != info.board_id:
        raise fe.WrongBoardError(f"local check: image is for board 0x{h.board_id:08X}, the drive "
                            f"is board 0x{info.board_id:08X}")
    if len(image.to_bytes()) > info.slot_capacity:
        raise fe.ImageTooLargeError(f"local check: image is {len(image.to_bytes())} bytes, a slot "
                               f"takes {info.slot_capacity}")
    if h.rollback_counter < info.rollback_min:
        raise fe.RollbackRefusedError(f"local check: anti-rollback counter {h.rollback_counter} is "
                                 f"below the drive's {info.rollback_min}")
    if info.trusted_keys is not None and h.key_id not in info.trusted_keys:
        raise fe.UnknownKeyError(f"local check: signed by key 0x{h.key_id:08X}, the drive trusts "
                                 f"{', '.join(f'0x{k:08X}' for k in info.trusted_keys)}")
    if info.revoked_keys is not None and h.key_id in info.revoked_keys:
        raise fe.RevokedKeyError(f"local check: signed by key 0x{h.key_id:08X}, which the drive "
                                 f"has revoked (key list {info.key_seq})")


def _routine_status(resp: udsoncan.Response) -> int:
    rec = resp.service_data.routine_status_record
    return rec[0] if rec else 0


def _drive_verdict(client: udsoncan.client.Client) -> str:
    try:
        v = client.read_data_by_identifier_first(DID["last_verdict"])
        return VERDICTS.get(int(v), f"verdict {v}")
    except Exception:
        return "unknown"


def wait_for_version(opts: BusOptions, version: str, timeout_s: float,
                     request_timeout_s: float, transport: Transport | None = None) -> DriveInfo:
    deadline = time.monotonic() + timeout_s
    last: DriveInfo | None = None
    err: Exception | None = None
    while time.monotonic() < deadline:
        try:
            with uds_client(opts, request_timeout_s=request_timeout_s,
                            transport=transport) as c:
                last = read_info(c)
                if last.version == version:
                    return last
        except fe.FlashError as e:
            err = e
        time.sleep(0.2)
    if last is not None:
        raise fe.NotUpdatedError(f"after reset: the drive runs {last.version}, not {version} "
                            f"(slot {last.running_slot}); the new image did not confirm "
                            "itself and the drive went back to the previous one")
    raise fe.NoResponseError(
        f"after reset: no answer from the drive within {timeout_s:g} s ({err})")


def use_drive_secret(c: udsoncan.client.Client, secret: bytes | None,
                     master: bytes | None) -> None:
    """Unlock with the given secret, else the provisioned drive's derived one, else (a
    drive never provisioned, test builds) the client's TEST secret."""
    if secret is None:
        try:
            dev = security.read_device_id(c)
        except Exception as e:
            _fail("identify (device id)", e)
        secret = security.secret_for(dev, master if master is not None
                                     else security.load_master(None), "SecurityAccess")
    if secret is not None:
        key_secret = secret
        c.set_config("security_algo",
                     lambda level, seed, params: security_key(bytes(seed), key_secret))


def unlock(c: udsoncan.client.Client) -> None:
    try:
        c.unlock_security_access(int(UDS["security"]["level"]))
    except uexc.NegativeResponseException as e:
        if e.response.code == 0x22:
            raise fe.SecurityDeniedError(
                "SecurityAccess: drive answered negative response 0x22 (conditionsNotCorrect): "
                "it has no secret to check a key against (a production drive that was never "
                "provisioned: hil provision)") from e
        _fail("SecurityAccess", e)
    except Exception as e:
        _fail("SecurityAccess", e)


def flash_image(opts: BusOptions, image: img_mod.Image, *, secret: bytes | None = None,
                master: bytes | None = None,
                local_checks: bool = True, progress: Progress | None = None,
                request_timeout_s: float = 5.0, boot_timeout_s: float = 30.0,
                reset: bool = True) -> FlashReport:
    """Flash image into the drive; returns once the drive runs it. Raises FlashError."""
    t0 = time.monotonic()
    steps: dict[str, float] = {}
    data = image.to_bytes()
    transport = choose_transport(opts)
    with uds_client(opts, secret, request_timeout_s, transport) as c:
        old = read_info(c, with_keys=local_checks)
        if local_checks:
            check_header(image, old)
        use_drive_secret(c, secret, master)
        ts = time.monotonic()
        _programming_session(c)
        steps["session_security_s"] = time.monotonic() - ts
        ts = time.monotonic()
        try:
            c.start_routine(RID["erase"], data[:img_mod.header_size()])
        except uexc.NegativeResponseException as e:
            if e.response.code == 0x31:
                raise verdict_error(_drive_verdict(c), "erase (drive's header check)") from e
            _fail("RoutineControl erase", e)
        except Exception as e:
            _fail("RoutineControl erase", e)
        steps["erase_s"] = time.monotonic() - ts
        try:
            r = c.request_download(MemoryLocation(0, len(data), 32, 32))
        except Exception as e:
            _fail("RequestDownload", e)
        block_len = transport.block_len(int(r.service_data.max_length)) - 2
        blocks = (len(data) + block_len - 1) // block_len
        ts = time.monotonic()
        for i in range(blocks):
            chunk = data[i * block_len:(i + 1) * block_len]
            for attempt in range(TRANSFER_RETRIES + 1):
                try:
                    # A lost frame or response: send the same block (same counter) again;
                    # the drive acknowledges a repeated block without rewriting it.
                    c.transfer_data((i + 1) & 0xFF, chunk)
                    break
                except uexc.TimeoutException as e:
                    if attempt == TRANSFER_RETRIES:
                        _fail("TransferData", e, block=i + 1)
                except Exception as e:
                    _fail("TransferData", e, block=i + 1)
            if progress is not None:
                progress(i + 1, blocks, min((i + 1) * block_len, len(data)), len(data))
        transfer_s = time.monotonic() - ts
        steps["transfer_s"] = transfer_s
        try:
            c.request_transfer_exit()
        except Exception as e:
            _fail("RequestTransferExit", e)
        ts = time.monotonic()
        try:
            status = _routine_status(c.start_routine(RID["check_memory"]))
        except Exception as e:
            _fail("RoutineControl checkMemory", e)
        if status != 0:
            raise verdict_error(VERDICTS.get(status, str(status)), "checkMemory (drive)")
        steps["check_memory_s"] = time.monotonic() - ts
        try:
            status = _routine_status(c.start_routine(RID["check_dependencies"]))
        except Exception as e:
            _fail("RoutineControl checkProgrammingDependencies", e)
        if status != 0:
            raise verdict_error(VERDICTS.get(status, str(status)), "checkDependencies (drive)")
        if not reset:
            return FlashReport(old, old, len(data), blocks, block_len, transfer_s,
                               time.monotonic() - t0, steps, transport.describe())
        try:
            c.ecu_reset(1)
        except Exception as e:
            _fail("ECUReset", e)
    ts = time.monotonic()
    time.sleep(0.5)   # let the boot stage verify and exec before the first request
    new = wait_for_version(opts, image.header.version, boot_timeout_s, request_timeout_s,
                           transport)
    steps["reboot_s"] = time.monotonic() - ts
    return FlashReport(old, new, len(data), blocks, block_len, transfer_s,
                       time.monotonic() - t0, steps, transport.describe())


def text_progress(stream=sys.stderr) -> Progress:
    """A progress bar on a terminal, a line per 10 % elsewhere."""
    start = time.monotonic()
    last_pct = [-10]

    def show(block: int, blocks: int, done: int, total: int) -> None:
        pct = 100 * done // total
        rate = done / max(time.monotonic() - start, 1e-6) / 1024
        bar = "#" * (pct // 4) + "." * (25 - pct // 4)
        line = f"[{bar}] {pct:3d}% block {block}/{blocks} {rate:.1f} KiB/s"
        if stream.isatty():
            stream.write("\r" + line + ("\n" if block == blocks else ""))
            stream.flush()
        elif pct >= last_pct[0] + 10 or block == blocks:
            last_pct[0] = pct
            stream.write(line + "\n")
    return show


def _programming_session(c: udsoncan.client.Client) -> None:
    """Extended, then programming session, then SecurityAccess: what a download needs."""
    for step, sess in (("DiagnosticSessionControl extended", 3),
                       ("DiagnosticSessionControl programming", 2)):
        try:
            c.change_session(sess)
        except Exception as e:
            _fail(step, e)
    unlock(c)


def push_key_update(opts: BusOptions, update: bytes, *, secret: bytes | None = None,
                    master: bytes | None = None, request_timeout_s: float = 5.0) -> KeyState:
    """Send a signed key update (programming session, SecurityAccess); returns the key
    list the drive then holds. Raises KeyUpdateRefusedError with the drive's verdict."""
    with uds_client(opts, secret, request_timeout_s) as c:
        use_drive_secret(c, secret, master)
        _programming_session(c)
        try:
            status = _routine_status(c.start_routine(RID["update_keys"], update))
        except Exception as e:
            _fail("RoutineControl update_keys", e)
        if status != 0:
            name = VERDICTS.get(status, str(status))
            raise fe.KeyUpdateRefusedError(
                f"update_keys (drive): key update refused: {_VERDICT_TEXT.get(name, name)}")
        state = read_keys(c)
        try:
            c.change_session(1)
        except Exception as e:
            _fail("DiagnosticSessionControl default", e)
        return state
