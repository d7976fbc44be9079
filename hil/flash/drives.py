"""Which drives are on a bus: one functional TesterPresent (every node answers on its own
UDS_RESPONSE id), then each answering node identified over its physical ids."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import can
import udsoncan.exceptions as uexc
from udsoncan.client import Client

import protocols
from hil import rig
from hil.flash import errors as fe
from hil.flash.uds import BusOptions, IsotpChoice, uds_client, uds_ids

UDS = protocols.load_uds()
FUNCTIONAL_ID = int(UDS["addressing"]["functional_request"])
PADDING = int(UDS["addressing"]["padding"])
DID = UDS["dids"]
TESTER_PRESENT = bytes([0x02, 0x3E, 0x00])  # ISO-TP single frame: length 2, 3E 00


@dataclass
class DriveSeen:
    node_id: int
    state: str
    version: str
    board_id: int | None  # None: a drive without a boot stage (nothing to flash) says none
    running_slot: int | None


def answering_nodes(bus_cfg: rig.BusConfig, listen_s: float = 0.5) -> list[int]:
    """Node ids whose drive answered a functional TesterPresent within listen_s."""
    responses = {uds_ids(n)[1]: n for n in range(protocols.NODE_ID_MIN, protocols.NODE_ID_MAX + 1)}
    bus = rig.open_bus(bus_cfg, can_filters=[
        {"can_id": i, "can_mask": 0x7FF, "extended": False} for i in responses])
    try:
        bus.send(can.Message(arbitration_id=FUNCTIONAL_ID, is_extended_id=False,
                             data=TESTER_PRESENT.ljust(8, bytes([PADDING]))))
        seen: set[int] = set()
        deadline = time.monotonic() + listen_s
        while (rem := deadline - time.monotonic()) > 0:
            msg = bus.recv(rem)
            if msg is None:
                break
            if msg.arbitration_id in responses and bytes(msg.data[:3]) == b"\x02\x7e\x00":
                seen.add(responses[msg.arbitration_id])
        return sorted(seen)
    finally:
        bus.shutdown()


def _read(c: Client, name: str, optional: bool = False) -> Any:
    did = int(DID[name])
    try:
        return c.read_data_by_identifier([did]).service_data.values[did]
    except uexc.NegativeResponseException as e:
        if optional and e.response.code == 0x31:  # requestOutOfRange: this drive has none
            return None
        raise fe.NegativeResponseError(f"read {name}: negative response "
                                       f"0x{e.response.code:02X}", e.response.code) from e
    except uexc.TimeoutException as e:
        raise fe.NoResponseError(f"read {name}: no answer from the drive ({e})") from e


def identify(opts: BusOptions, request_timeout_s: float = 5.0) -> DriveSeen:
    """The drive at opts.node_id over UDS: state, version, board (fe.NoResponseError if
    it does not answer)."""
    states = {v: k for k, v in protocols.drive_states().items()}
    with uds_client(opts, request_timeout_s=request_timeout_s) as c:
        st = int(_read(c, "drive_state"))
        return DriveSeen(opts.node_id, states.get(st, str(st)), str(_read(c, "sw_version")),
                         _read(c, "board_id", optional=True),
                         _read(c, "running_slot", optional=True))


def list_drives(bus_cfg: rig.BusConfig, listen_s: float = 0.5,
                request_timeout_s: float = 5.0, isotp: IsotpChoice | None = None
                ) -> list[DriveSeen]:
    return [identify(BusOptions(bus_cfg, node, isotp), request_timeout_s)
            for node in answering_nodes(bus_cfg, listen_s)]
