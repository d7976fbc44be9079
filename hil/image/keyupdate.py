"""Key updates: the signed revocation list a drive keeps (protocols/image.toml [key_update]).

A drive takes an update only if a built-in trusted key that it has not revoked signed it,
its seq is above the drive's, it keeps every key id the drive revoked before, and it
leaves at least one trusted key. Sent with ``hil keys push`` (the update_keys routine).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import nacl.exceptions
import nacl.signing

import protocols
from hil.image import ImageError, key_id, layout
from hil.image.signers import Signer, verify_signature

_KIND = {"u8": "B", "u16": "H", "u32": "I"}


def _spec() -> tuple[dict, dict]:
    lay = layout()
    return lay["key_update"], lay["key_update_fields"]


@dataclass
class KeyUpdate:
    board_id: int
    seq: int
    revoked: list[int] = field(default_factory=list)
    signer_key_id: int = 0
    signature: bytes = b"\0" * 64

    def pack(self) -> bytes:
        hd, fields = _spec()
        if not 0 < self.seq < 2**32:
            raise ImageError(f"key update: seq {self.seq} is not 1..2^32-1")
        if len(self.revoked) > int(hd["max_revoked"]):
            raise ImageError(f"key update: {len(self.revoked)} revoked keys, at most "
                             f"{hd['max_revoked']}")
        if len(set(self.revoked)) != len(self.revoked):
            raise ImageError("key update: a key id is listed twice")
        vals: dict[str, object] = {
            "magic": hd["magic"], "format_version": hd["version"],
            "n_revoked": len(self.revoked), "board_id": self.board_id, "seq": self.seq,
            "signer_key_id": self.signer_key_id, "signature": self.signature,
            "revoked": b"".join(struct.pack("<I", k) for k in self.revoked).ljust(
                int(fields["revoked"]["size"]), b"\0"),
        }
        out = bytearray(int(hd["size"]))
        for name, f in fields.items():
            off, size, kind = int(f["offset"]), int(f["size"]), f["kind"]
            v = vals.get(name, bytes(size) if kind == "bytes" else 0)
            out[off:off + size] = bytes(v) if kind == "bytes" else struct.pack(  # type: ignore[arg-type]
                "<" + _KIND[kind], int(v))  # type: ignore[call-overload]
        return bytes(out)

    @classmethod
    def unpack(cls, raw: bytes, where: str = "key update") -> KeyUpdate:
        hd, fields = _spec()
        if len(raw) != int(hd["size"]):
            raise ImageError(f"{where}: {len(raw)} bytes, a key update has {hd['size']}")
        v: dict[str, object] = {}
        for name, f in fields.items():
            off, size, kind = int(f["offset"]), int(f["size"]), f["kind"]
            chunk = raw[off:off + size]
            v[name] = bytes(chunk) if kind == "bytes" else struct.unpack(
                "<" + _KIND[kind], chunk)[0]
        if v["magic"] != hd["magic"] or v["format_version"] != hd["version"]:
            raise ImageError(f"{where}: not a key update (magic or version)")
        n = int(v["n_revoked"])  # type: ignore[call-overload]
        rev = bytes(v["revoked"])  # type: ignore[arg-type]
        return cls(board_id=int(v["board_id"]), seq=int(v["seq"]),  # type: ignore[call-overload]
                   revoked=[struct.unpack_from("<I", rev, 4 * i)[0] for i in range(n)],
                   signer_key_id=int(v["signer_key_id"]),  # type: ignore[call-overload]
                   signature=bytes(v["signature"]))  # type: ignore[arg-type]

    def signed_part(self) -> bytes:
        return self.pack()[:int(_spec()[0]["signed_size"])]


def make(board_id: int, seq: int, revoked: list[int], signer: Signer) -> bytes:
    """A signed key update, ready for the update_keys routine."""
    upd = KeyUpdate(board_id=board_id, seq=seq, revoked=list(revoked),
                    signer_key_id=key_id(signer.public_key()))
    msg = upd.signed_part()
    sig = signer.sign(msg)
    verify_signature(signer, msg, sig)
    upd.signature = sig
    return upd.pack()


def verify(raw: bytes, public_key: bytes) -> bool:
    upd = KeyUpdate.unpack(raw)
    if key_id(public_key) != upd.signer_key_id:
        return False
    try:
        nacl.signing.VerifyKey(public_key).verify(upd.signed_part(), upd.signature)
        return True
    except nacl.exceptions.BadSignatureError:
        return False


def default_board_id() -> int:
    return protocols.load_boards()["linux"]
