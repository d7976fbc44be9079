"""ISO-TP (ISO 15765-2) first frames for tools that read or write raw CAN frames (the
flash bench, the tests' recorders); the drives and the client use full stacks. Both
forms: the 12-bit length, and above FF12_MAX the 2016 escape (12 bits 0, 32-bit length)."""

from __future__ import annotations

from protocols import load_uds

FF12_MAX = int(load_uds()["isotp"]["ff12_max"])
FF32_MAX = (1 << 32) - 1


def first_frame_pci(length: int) -> bytes:
    """The PCI of a first frame announcing a PDU of length bytes; its data follow it."""
    if not 7 < length <= FF32_MAX:
        raise ValueError(f"a first frame announces 8..{FF32_MAX} bytes, not {length}")
    if length <= FF12_MAX:
        return bytes([0x10 | length >> 8, length & 0xFF])
    return bytes([0x10, 0]) + length.to_bytes(4, "big")


def first_frame(pdu: bytes) -> bytes:
    """The 8-byte first frame of pdu: its PCI and as many of its bytes as fit."""
    pci = first_frame_pci(len(pdu))
    return pci + pdu[:8 - len(pci)]


def parse_first_frame(frame: bytes) -> tuple[int, int]:
    """(PDU length, offset in frame of the PDU's first byte) of a first frame."""
    n = ((frame[0] & 0xF) << 8) | frame[1]
    return (n, 2) if n else (int.from_bytes(frame[2:6], "big"), 6)
