"""Drive parameters over UDS: every parameter of protocols/params.toml is a data
identifier (its `did`), 4 bytes IEEE-754 float32 big-endian in its unit. Writes need
the extended session and a drive that is not ENABLED."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import udsoncan.exceptions as uexc
from udsoncan.client import Client

import protocols
from hil.flash import errors as fe
from hil.flash.uds import BusOptions, f32, uds_client
from hil.rig import BusConfig


def _defs(names: list[str]) -> list[protocols.ParamDef]:
    params = protocols.load_params()
    unknown = [n for n in names if n not in params]
    if unknown:
        raise fe.FlashError(f"unknown parameter(s) {', '.join(unknown)} "
                            "(see protocols/params.toml)")
    return [params[n] for n in names]


def read_params_on(opts: BusOptions, names: list[str] | None = None,
                   request_timeout_s: float = 5.0) -> dict[str, float]:
    defs = _defs(names) if names is not None else list(protocols.load_params().values())
    with uds_client(opts, request_timeout_s=request_timeout_s) as c:
        return _read_all(c, defs)


def _nrc_error(what: str, e: uexc.NegativeResponseException) -> fe.NegativeResponseError:
    why = {0x22: "the drive is ENABLED (disable it first)",
           0x31: "value out of range for the drive"}.get(e.response.code, "")
    return fe.NegativeResponseError(
        f"{what}: negative response 0x{e.response.code:02X} ({e.response.code_name}) "
        f"{why}".strip(), e.response.code)


def _read_all(c: Client, defs: list[protocols.ParamDef]) -> dict[str, float]:
    out: dict[str, float] = {}
    for p in defs:
        try:
            out[p.name] = float(c.read_data_by_identifier_first(p.did))
        except uexc.NegativeResponseException as e:
            raise _nrc_error(f"read {p.name} (DID 0x{p.did:04X})", e) from e
        except uexc.TimeoutException as e:
            raise fe.NoResponseError(f"read {p.name} (DID 0x{p.did:04X}): no answer") from e
    return out


def _write_in_session(c: Client, defs: list[protocols.ParamDef],
                      values: dict[str, float]) -> dict[str, float]:
    """Write and read back each of ``defs``. The drive checks every write against the
    parameters it already holds (e.g. a lead corner against period_s), so a value refused
    as out of range that passed its own range check is retried after the others: the
    order of a scenario's table must not matter."""
    out: dict[str, float] = {}
    pending = list(defs)
    while pending:
        deferred: list[tuple[protocols.ParamDef, uexc.NegativeResponseException]] = []
        for p in pending:
            what = f"write {p.name}={values[p.name]!r} (DID 0x{p.did:04X})"
            try:
                c.write_data_by_identifier(p.did, float(values[p.name]))
                out[p.name] = float(c.read_data_by_identifier_first(p.did))
            except uexc.NegativeResponseException as e:
                if e.response.code != 0x31:
                    raise _nrc_error(what, e) from e
                deferred.append((p, e))
                continue
            except uexc.TimeoutException as e:
                raise fe.NoResponseError(f"{what}: no answer") from e
            if out[p.name] != f32(float(values[p.name])):
                raise fe.FlashError(f"write {p.name}: read back {out[p.name]!r}, "
                                    f"wrote {values[p.name]!r}")
        if len(deferred) == len(pending):  # no progress: the combination itself is refused
            p, e = deferred[0]
            raise _nrc_error(f"write {p.name}={values[p.name]!r} (DID 0x{p.did:04X}) with "
                             f"the other parameters", e) from e
        pending = [p for p, _ in deferred]
    return out


@contextlib.contextmanager
def _extended_session(opts: BusOptions, request_timeout_s: float) -> Iterator[Client]:
    with uds_client(opts, request_timeout_s=request_timeout_s) as c:
        try:
            c.change_session(3)
        except uexc.NegativeResponseException as e:
            raise _nrc_error("extended session", e) from e
        except uexc.TimeoutException as e:
            raise fe.NoResponseError("extended session: no answer from the drive") from e
        try:
            yield c
        finally:
            try:
                c.change_session(1)
            except Exception:   # the session times out on its own (S3) anyway
                pass


def _checked_defs(values: dict[str, float]) -> list[protocols.ParamDef]:
    defs = _defs(list(values))
    for p in defs:
        why = p.check(values[p.name])
        if why is not None:
            raise fe.FlashError(f"parameter {p.name}: {why}")
    return defs


def write_params_on(opts: BusOptions, values: dict[str, float],
                    request_timeout_s: float = 5.0) -> dict[str, float]:
    """Write and read back; returns the values the drive holds (float32)."""
    defs = _checked_defs(values)
    with _extended_session(opts, request_timeout_s) as c:
        return _write_in_session(c, defs, values)


def apply_params(channel: str, node_id: int, values: dict[str, float],
                 interface: str = "socketcan", bitrate: int | None = None,
                 request_timeout_s: float = 5.0) -> tuple[dict[str, float], list[str]]:
    """Make the drive hold exactly ``values`` (a scenario's whole firmware table).

    Reads every parameter, writes those that differ, then reads all back and compares, so a
    run never starts on a parameter the drive did not take. Returns (what the drive now
    holds, the names written)."""
    defs = _checked_defs(values)
    with _extended_session(BusOptions(BusConfig(interface, channel, bitrate), node_id),
                           request_timeout_s) as c:
        held = _read_all(c, defs)
        todo = [p for p in defs if held[p.name] != f32(float(values[p.name]))]
        _write_in_session(c, todo, values)
        now = _read_all(c, defs)
    wrong = [f"{n} holds {now[n]!r}, wanted {values[n]!r}" for n in now
             if now[n] != f32(float(values[n]))]
    if wrong:
        raise fe.FlashError("drive parameters after writing: " + "; ".join(wrong))
    return now, [p.name for p in todo]


def write_params(channel: str, node_id: int, values: dict[str, float],
                 interface: str = "socketcan", bitrate: int | None = None) -> dict[str, float]:
    """Set a scenario's firmware parameters over UDS (for the orchestrator).

    Checks every value against protocols/params.toml first, then writes each in the
    extended session and reads it back. Raises hil.flash.errors.FlashError (a HilError)
    naming the parameter on any refusal (drive ENABLED, out of range, no answer).
    Returns the values now in the drive (float32-rounded).
    """
    return write_params_on(BusOptions(BusConfig(interface, channel, bitrate), node_id), values)


def read_params(channel: str, node_id: int, names: list[str] | None = None,
                interface: str = "socketcan", bitrate: int | None = None) -> dict[str, float]:
    """Read parameters (all when names is None) from the drive over UDS."""
    return read_params_on(BusOptions(BusConfig(interface, channel, bitrate), node_id), names)
