"""E2E protection (protocols/e2e.toml): the CRC against the catalogue and AUTOSAR's own
check values, the shared vectors the C side is tested against too, and the errors it must
catch."""

from __future__ import annotations

import itertools

import pytest

import protocols
from protocols import e2e
from protocols.codec import MessageCodec


def _bitwise_crc8(data: bytes) -> int:
    """CRC-8/SAE-J1850 straight from its definition (no table): the reference."""
    reg = 0xFF
    for b in data:
        reg ^= b
        for _ in range(8):
            reg = ((reg << 1) ^ 0x1D) & 0xFF if reg & 0x80 else (reg << 1) & 0xFF
    return reg ^ 0xFF


def _vectors() -> list[list[str]]:
    return [ln.split() for ln in (protocols.VECTORS_DIR / "e2e.txt").read_text().splitlines()
            if ln.strip() and not ln.startswith("#")]


def test_crc_matches_its_definition_and_check_value():
    cfg = e2e.load_e2e()["crc"]
    assert e2e.crc8(b"123456789") == cfg["check"] == 0x4B
    for n in range(12):
        data = bytes((i * 37 + n) & 0xFF for i in range(n))
        assert e2e.crc8(data) == _bitwise_crc8(data)


def test_crc_vectors_include_autosar_check_values():
    crcs = {v[1]: int(v[2], 16) for v in _vectors() if v[0] == "CRC8"}
    # AUTOSAR SWS CRC Library, Crc_CalculateCRC8 check values
    assert crcs["00000000"] == 0x59 and crcs["f20183"] == 0x37
    assert crcs["0faa0055"] == 0x79 and crcs["ffffffff"] == 0x74
    for hexdata, want in crcs.items():
        data = b"" if hexdata == "-" else bytes.fromhex(hexdata)
        assert e2e.crc8(data) == want == _bitwise_crc8(data)


@pytest.mark.parametrize("msg,node,hexdata", [v[1:] for v in _vectors() if v[0] == "FRAME"])
def test_frame_vectors_hold_for_their_node_only(msg, node, hexdata):
    data, node = bytes.fromhex(hexdata), int(node)
    c = MessageCodec(msg, node)
    assert c.e2e_problem(data) is None
    # the CRC covers the identifier (low byte, high byte) and the other seven bytes
    cid = protocols.frame_id(msg, node)
    body = bytes([cid & 0xFF, cid >> 8]) + data[:7]
    assert data[7] == _bitwise_crc8(body)
    assert c.encode(c.decode(data)) == data
    other = 1 if node != 1 else 2
    assert "CRC" in (MessageCodec(msg, other).e2e_problem(data) or "")


def test_every_one_and_two_bit_error_and_every_short_burst_is_caught():
    """What CRC-8/SAE-J1850 guarantees over our 72 protected bits and the CRC byte: every
    1- and 2-bit error (Hamming distance 3 at this length) and every burst of up to 8 bits
    in wire order;
    of other errors about 1 in 256 pass (3-bit errors here: 198 of 41,664, 0.5 %)."""
    c = MessageCodec("SENSOR", 1)
    w = int.from_bytes(c.encode({"tick": 1234, "pos_m": 2.5e-4}), "little")

    def caught(bad: int) -> bool:
        return c.e2e_problem(bad.to_bytes(8, "little")) is not None

    for n in (1, 2):
        for bits in itertools.combinations(range(64), n):
            assert caught(w ^ sum(1 << b for b in bits)), bits
    # bursts in the order CAN sends the bits and the CRC takes them: byte 0 first, each
    # byte's most significant bit first (the CRC byte is the last)
    def serial(p: int) -> int:
        return 1 << (8 * (p // 8) + 7 - p % 8)

    for length in range(1, 9):
        for start in range(64 - length + 1):
            for inner in range(1 << max(length - 2, 0)):  # both ends of a burst are flipped
                ps = [start, start + length - 1] + [start + 1 + i for i in range(length - 2)
                                                    if inner >> i & 1]
                assert caught(w ^ sum(serial(p) for p in set(ps))), (start, length, inner)
    missed = sum(not caught(w ^ sum(1 << b for b in bits))
                 for bits in itertools.combinations(range(64), 3))
    assert missed == 198  # this frame's undetected 3-bit patterns: the stated residue


def test_protected_messages_and_layout():
    p = e2e.protections()
    assert set(p) == {"SENSOR", "ACTUATION", "COMMAND"}
    db = protocols.load_db()
    for name, prot in p.items():
        m = db.get_message_by_name(name)
        assert m.length == 8  # classic frames: the CRC took the room of narrower fields
        used = set()
        for s in m.signals:
            bits = set(range(s.start, s.start + s.length))
            assert not used & bits, (name, s.name)
            used |= bits
        assert set(range(8 * prot.crc_byte, 8 * prot.crc_byte + 8)) <= used
    assert p["COMMAND"].counter == "seq" and p["COMMAND"].max_delta == 127
    assert p["SENSOR"].counter == p["ACTUATION"].counter == "tick"


def test_problem_names_the_frame_and_the_crcs():
    c = MessageCodec("COMMAND", 3)
    data = bytearray(c.encode({"mode": 1, "seq": 9, "force_cmd_n": 0.1}))
    data[2] ^= 0x10
    why = c.e2e_problem(bytes(data))
    assert why is not None and why.startswith("COMMAND 0x013: CRC 0x")
    assert "expected 0x" in why
    assert "no CRC byte" in (c.e2e_problem(bytes(data[:5])) or "")
    assert MessageCodec("STATUS").e2e_problem(b"\0" * 8) is None  # not protected


def test_fast_path_crc_word_equals_the_codec():
    c = MessageCodec("ACTUATION", 7)
    assert c.e2e is not None
    state = e2e.crc_state(c.can_id)
    for k in range(0, 70000, 997):
        d = c.encode({"tick": k & 0xFFFF, "i_ref_a": k * 1e-5 - 0.3, "state": 2})
        w = int.from_bytes(d, "little")
        assert e2e.crc_word(state, w, c.e2e.crc_byte) == d[7]


@pytest.mark.parametrize("crc_byte", [0, 3, 7])
def test_crc_word_skips_the_crc_byte_wherever_it_is(crc_byte):
    w = 0x0123456789ABCDEF
    d = w.to_bytes(8, "little")
    body = bytes([0x21, 0x00]) + d[:crc_byte] + d[crc_byte + 1:]
    assert e2e.crc_word(e2e.crc_state(0x21), w, crc_byte) == _bitwise_crc8(body)
