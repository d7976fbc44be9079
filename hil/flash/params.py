"""Drive parameters over UDS: every parameter of protocols/params.toml is a data
identifier (its `did`), 4 bytes IEEE-754 float32 big-endian in its unit. Writes need
the extended session and a drive that is not ENABLED."""

from __future__ import annotations

import udsoncan.exceptions as uexc

import protocols
from hil.flash import errors as fe
from hil.flash.uds import BusOptions, f32, uds_client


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
    out: dict[str, float] = {}
    with uds_client(opts, request_timeout_s=request_timeout_s) as c:
        for p in defs:
            try:
                out[p.name] = float(c.read_data_by_identifier_first(p.did))
            except uexc.NegativeResponseException as e:
                raise fe.NegativeResponseError(
                    f"read {p.name} (DID 0x{p.did:04X}): negative response "
                    f"0x{e.response.code:02X} ({e.response.code_name})", e.response.code) from e
            except uexc.TimeoutException as e:
                raise fe.NoResponseError(f"read {p.name} (DID 0x{p.did:04X}): no answer") from e
    return out


def write_params_on(opts: BusOptions, values: dict[str, float],
                    request_timeout_s: float = 5.0) -> dict[str, float]:
    """Write and read back; returns the values the drive holds (float32)."""
    defs = _defs(list(values))
    for p in defs:
        why = p.check(values[p.name])
        if why is not None:
            raise fe.FlashError(f"parameter {p.name}: {why}")
    out: dict[str, float] = {}
    with uds_client(opts, request_timeout_s=request_timeout_s) as c:
        try:
            c.change_session(3)
        except uexc.NegativeResponseException as e:
            raise fe.NegativeResponseError(
                f"extended session: negative response 0x{e.response.code:02X}"
                f" ({e.response.code_name})", e.response.code) from e
        except uexc.TimeoutException as e:
            raise fe.NoResponseError("extended session: no answer from the drive") from e
        try:
            for p in defs:
                try:
                    c.write_data_by_identifier(p.did, float(values[p.name]))
                    out[p.name] = float(c.read_data_by_identifier_first(p.did))
                except uexc.NegativeResponseException as e:
                    why = {0x22: "the drive is ENABLED (disable it first)",
                           0x31: "value out of range for the drive"}.get(e.response.code, "")
                    raise fe.NegativeResponseError(
                        f"write {p.name}={values[p.name]!r} (DID 0x{p.did:04X}): negative "
                        f"response 0x{e.response.code:02X} ({e.response.code_name}) {why}".strip(),
                        e.response.code) from e
                except uexc.TimeoutException as e:
                    raise fe.NoResponseError(
                        f"write {p.name} (DID 0x{p.did:04X}): no answer") from e
                if out[p.name] != f32(float(values[p.name])):
                    raise fe.FlashError(f"write {p.name}: read back {out[p.name]!r}, "
                                        f"wrote {values[p.name]!r}")
        finally:
            try:
                c.change_session(1)
            except Exception:   # the session times out on its own (S3) anyway
                pass
    return out


def write_params(channel: str, node_id: int, values: dict[str, float],
                 interface: str = "socketcan", bitrate: int | None = None) -> dict[str, float]:
    """Set a scenario's firmware parameters over UDS (for the orchestrator).

    Checks every value against protocols/params.toml first, then writes each in the
    extended session and reads it back. Raises hil.flash.errors.FlashError (a HilError)
    naming the parameter on any refusal (drive ENABLED, out of range, no answer).
    Returns the values now in the drive (float32-rounded).
    """
    return write_params_on(BusOptions(interface, channel, bitrate, node_id), values)


def read_params(channel: str, node_id: int, names: list[str] | None = None,
                interface: str = "socketcan", bitrate: int | None = None) -> dict[str, float]:
    """Read parameters (all when names is None) from the drive over UDS."""
    return read_params_on(BusOptions(interface, channel, bitrate, node_id), names)
