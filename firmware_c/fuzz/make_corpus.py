"""Write the seed corpora in corpus/<fuzzer>/ (small, checked in; rerun after a format change)."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

HERE = Path(__file__).parent / "corpus"
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository: protocols/
from protocols.codec import MessageCodec  # noqa: E402  (the layouts, with E2E CRCs)

SENSOR, COMMAND = MessageCodec("SENSOR"), MessageCodec("COMMAND")  # node 1, as the harness
FIX_CRC, FIX_SEQ = 1, 2  # record flags (fuzz_drive_frames.c)


def drive_rec(can_id: int, dlc: int, dt_us: int, data: bytes, flags: int = 0) -> bytes:
    # [id_lo, id_hi | dlc << 3, dt_us, flags, data x 8]; id_lo 0xC0.. selects a raw id
    return bytes([0xC0 | (can_id & 0x3F) if can_id not in (0x011, 0x021) else
                  (1 if can_id == 0x021 else 0), ((can_id >> 8) & 7) | (dlc << 3), dt_us,
                  flags]) + data.ljust(8, b"\0")[:8]


def sensor(tick: int, pos_raw: int) -> bytes:
    tick_mask = SENSOR.signal("tick").mask
    return SENSOR.encode({"tick": tick & tick_mask, "pos_m": pos_raw * 1e-11})


def command(mode: int, clear: int, force_micro_n: int, seq: int = 1) -> bytes:
    return COMMAND.encode({"mode": mode, "clear_fault": clear, "seq": seq,
                           "force_cmd_n": force_micro_n * 1e-6})


def flip(data: bytes, bit: int) -> bytes:
    return (int.from_bytes(data, "little") ^ (1 << bit)).to_bytes(8, "little")


def isotp_rec(flags: int, dlc: int, dt_ms: int, data: bytes) -> bytes:
    return bytes([flags, dlc, dt_ms]) + data.ljust(8, b"\xcc")[:8]


def uds_req(dt_ms: int, req: bytes) -> bytes:
    return bytes([len(req), dt_ms]) + req


def header(payload_len: int, sig0: int) -> bytes:
    h = bytearray(128)
    struct.pack_into("<IHHIBBBBII", h, 0, 0x4D494846, 2, 128, 0x46480001, 1, 0, 0, 0, 0,
                     payload_len)   # header version 2, key id 0 (the harness's one key)
    h[64] = sig0
    return bytes(h)


def main() -> None:
    seeds = {
        "fuzz_drive_frames": {
            "enable_run": b"\x01" + b"".join(drive_rec(0x021, 8, 100, sensor(k, 5_000_000))
                                             for k in range(1, 6)),
            "gap_clear": b"\x01" + drive_rec(0x021, 8, 100, sensor(1, 0))
            + drive_rec(0x021, 8, 100, sensor(40, 0)) + drive_rec(0x011, 8, 1, command(0, 1, 0, 2))
            + drive_rec(0x011, 8, 1, command(1, 0, 100_000, 3)),
            # E2E: a flipped low position bit, a stale COMMAND, and frames the harness
            # protects itself (FIX_CRC, FIX_SEQ) from arbitrary contents
            "e2e": b"\x01" + drive_rec(0x021, 8, 100, sensor(1, 5_000_000))
            + drive_rec(0x021, 8, 100, flip(sensor(2, 5_000_000), SENSOR.signal("pos_m").start))
            + drive_rec(0x011, 8, 1, command(1, 0, 200_000, 0))
            + drive_rec(0x021, 8, 100, bytes(range(8)), FIX_CRC)
            + drive_rec(0x011, 8, 1, bytes([1, 0, 0x40, 0x0d, 3, 0, 0, 0]), FIX_CRC | FIX_SEQ),
            "bad_len": b"\x01" + drive_rec(0x021, 7, 1, b"") + drive_rec(0x021, 12, 1, b"")
            + drive_rec(0x011, 3, 1, b""),
            "uds_id": b"\x00" + drive_rec(0x701, 8, 1, b"\x02\x10\x01"),
        },
        "fuzz_isotp": {
            "single": isotp_rec(4, 8, 0, b"\x03\x22\xf1\x89"),
            "multi": isotp_rec(0, 8, 0, b"\x10\x14abcdef") + isotp_rec(0, 8, 0, b"\x21ghijklm")
            + isotp_rec(4, 8, 0, b"\x22nopqrst"),
            "send_fc": isotp_rec(2, 3, 0, b"\x30\x00\x00") + isotp_rec(0, 3, 0, b"\x30\x02\x05"),
            "timeout": isotp_rec(0, 8, 0, b"\x10\x30abcdef") + isotp_rec(0, 8, 250, b"\x21zz"),
        },
        "fuzz_uds": {
            "sessions": uds_req(0, b"\x10\x01") + uds_req(0, b"\x10\x03") + uds_req(0, b"\x3e\x00"),
            "read": uds_req(0, b"\x22\xf1\x89") + uds_req(0, b"\x22\xf1\xa5\x21\x00"),
            "security": uds_req(0, b"\x10\x02") + uds_req(0, b"\x27\x01")
            + uds_req(0, b"\x27\x02" + bytes(8)),
            "write_long": uds_req(0, b"\x2e\x21\x00" + struct.pack(">f", 1.0))
            + uds_req(1, b"\x31\x01\xff\x00" + bytes(20)) + uds_req(0, b"\x34\x00\x44" + bytes(8)),
        },
        "fuzz_image_header": {
            "valid_unsigned": header(16, 0) + bytes(range(16)),
            "valid_signed": header(32, 0x5A) + bytes(range(32)),
            "bad_magic": b"XXXX" + header(16, 0x5A)[4:],
        },
    }
    for name, files in seeds.items():
        d = HERE / name
        d.mkdir(parents=True, exist_ok=True)
        for fname, blob in files.items():
            (d / fname).write_bytes(blob)


if __name__ == "__main__":
    main()
