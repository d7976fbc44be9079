"""Which ISO-TP stack the UDS client takes, its response code names, and the flash bench's
frame floor (no bus)."""

from __future__ import annotations

import pytest
import udsoncan

from bench.flash_bench import PHASES, block_phases, isotp_frames, session_minimum
from hil.flash import uds
from hil.rig import BusConfig, BusOpenError
from protocols.isotp import first_frame


def test_forced_user_space_stack_is_taken_and_said(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(uds.ISOTP_ENV, "user")
    t = uds.choose_transport(uds.BusOptions.socketcan("vcan0"))
    assert t.name == uds.USER and uds.ISOTP_ENV in t.why


def test_serial_adapter_gets_the_user_space_stack(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(uds.ISOTP_ENV, raising=False)
    t = uds.choose_transport(uds.BusOptions(BusConfig("slcan", "/dev/ttyACM0")))
    assert t.name == uds.USER and "slcan:/dev/ttyACM0, not classic SocketCAN" in t.why
    with pytest.raises(BusOpenError, match="kernel CAN_ISOTP asked for, but the bus is slcan"):
        uds.choose_transport(uds.BusOptions(BusConfig("slcan", "/dev/ttyACM0"), isotp="kernel"))


def test_bad_stack_name_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(uds.ISOTP_ENV, "fast")
    with pytest.raises(BusOpenError, match=r"FORCEHIL_ISOTP='fast': not one of auto, kernel, user"):
        uds.choose_transport(uds.BusOptions.socketcan("vcan0"))


def test_response_code_names_are_udsoncans() -> None:
    code = udsoncan.Response.Code
    assert code.get_name.__module__ == uds.__name__ != uds.UDSONCAN_CODE_NAME.__module__
    known = {v for k, v in vars(code).items() if not k.startswith("_") and isinstance(v, int)}
    assert len(known) > 40
    for c in [None, *known, *range(256)]:                     # unknown codes too: their number
        assert code.get_name(c) == uds.UDSONCAN_CODE_NAME(c), c


def _transfer(block: int) -> list[bytes]:
    """The frames of one TransferData exchange at the floor: FF, FC, CFs, response."""
    n = block + 2
    frames = [first_frame(bytes([0x36, 1]) + bytes(block)), bytes([0x30, 0, 0])]
    frames += [bytes([0x20 | (i & 0xF)]) + bytes(7) for i in range(1, isotp_frames(n))]
    return [*frames, bytes([0x02, 0x76, 1])]


def test_first_frame_escape_carries_two_data_bytes() -> None:
    assert isotp_frames(4095) == 1 + 585       # 12-bit FF: 6 data bytes, then 7 per CF
    assert isotp_frames(8194) == 1 + 1171      # escape FF: 2 data bytes


@pytest.mark.parametrize("block", [2048, 8192])
def test_session_floor_counts_other_pdus_and_flags_a_repeated_block(block: int) -> None:
    frames = [bytes([0x03, 0x22, 0xF1, 0x89]), bytes([0x06, 0x62, 0xF1, 0x89, 0x31, 0x2E, 0x30]),
              *_transfer(block), *_transfer(block)]
    assert session_minimum(frames, 2 * block, block) == len(frames)
    # A block sent twice (a lost response) is excess over the floor for the same bytes.
    again = frames + _transfer(block)
    assert session_minimum(again, 2 * block, block) == len(frames)


@pytest.mark.parametrize("block", [2048, 8192])
def test_block_phases_time_each_part_of_a_transfer(block: int) -> None:
    req, resp = uds.uds_ids(1)
    frames = _transfer(block) + _transfer(block)
    # each exchange: FF at 0, FC at +1 ms, CFs 0.01 ms apart, answer 0.5 ms after the last
    # CF, the next FF 3 ms after the answer
    stamped, t = [], 0
    for i, d in enumerate(frames):
        k = i % (len(frames) // 2)
        last_cf = len(frames) // 2 - 2
        t += (3_000_000 if k == 0 and i else 1_000_000 if k == 1 else
              500_000 if k == last_cf + 1 else 10_000 if k else 0)
        stamped.append((resp if k in (1, last_cf + 1) else req, d, t))
    ph = block_phases(stamped, req, resp)
    n_cf = isotp_frames(block + 2) - 1
    assert ph[PHASES[0]] == pytest.approx([1e-3, 1e-3])
    assert ph[PHASES[1]] == pytest.approx([n_cf * 1e-5] * 2)
    assert ph[PHASES[2]] == pytest.approx([5e-4] * 2)
    assert ph[PHASES[3]] == pytest.approx([3e-3])        # only between the two blocks
    # a request other than TransferData starts no block
    other = [(req, bytes([0x10, 20, 0x2E, 0xF1, 0x90, 0, 0, 0]), 0), (resp, bytes([0x30, 0, 0]), 1)]
    assert block_phases(other, req, resp) == {p: [] for p in PHASES}
