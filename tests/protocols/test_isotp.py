"""ISO-TP first frames (protocols/isotp.py) both ways, at the 12-bit form's limit and
in the escape form above it (ISO 15765-2:2016), against bytes spelled out here."""

from __future__ import annotations

import pytest

from protocols.isotp import FF12_MAX, first_frame, first_frame_pci, parse_first_frame


def test_the_12_bit_limit_is_the_standards() -> None:
    assert FF12_MAX == 4095


@pytest.mark.parametrize(("length", "frame"), [
    (8, bytes([0x10, 0x08, 0, 1, 2, 3, 4, 5])),
    (4095, bytes([0x1F, 0xFF, 0, 1, 2, 3, 4, 5])),
    (4096, bytes([0x10, 0x00, 0x00, 0x00, 0x10, 0x00, 0, 1])),    # the escape
    (8194, bytes([0x10, 0x00, 0x00, 0x00, 0x20, 0x02, 0, 1])),
], ids=["8", "4095", "4096-escape", "8194-escape"])
def test_first_frame_both_ways(length: int, frame: bytes) -> None:
    pdu = bytes(i & 0xFF for i in range(length))
    assert first_frame(pdu) == frame
    n, at = parse_first_frame(frame)
    assert (n, frame[at:]) == (length, pdu[:8 - at])


def test_the_escape_takes_32_bits_and_no_more() -> None:
    assert first_frame_pci((1 << 32) - 1) == bytes([0x10, 0, 0xFF, 0xFF, 0xFF, 0xFF])
    assert parse_first_frame(bytes([0x10, 0, 0xFF, 0xFF, 0xFF, 0xFF, 0, 0])) == ((1 << 32) - 1, 6)
    for length in (0, 7, 1 << 32):   # a single frame's lengths, and beyond 32 bits
        with pytest.raises(ValueError, match=f"not {length}$"):
            first_frame_pci(length)
