"""Firmware images: the header of protocols/image.toml, building, signing, inspecting.

An image is a 128-byte header followed by the payload (for the Linux port, a
forcehil-fw executable). The Ed25519 signature covers the header up to the signature
field, then the payload; the header names the signing key by its key id (the first 4
bytes of SHA-256 of the public key, little-endian). Keys are hex text files: a private
key holds the 32-byte Ed25519 seed, a public key the 32-byte verify key (``#`` lines are
comments). Signing goes through a signer (hil.image.signers): a key file, a PKCS#11
token or an external command, so that a private key can stay in an HSM.
"""

from __future__ import annotations

import hashlib
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import nacl.exceptions
import nacl.signing

import protocols
from hil.errors import HilError
from hil.image.signers import LocalKeySigner, Signer, SignerError, read_hex_key, verify_signature

DEFAULT_BOARD_ID = protocols.load_boards()["linux"]
_KIND = {"u8": "B", "u16": "H", "u32": "I"}


class ImageError(HilError):
    """A bad image or key file; the message names the file and what is wrong."""


def layout() -> dict:
    return protocols.load_image_layout()


def header_size() -> int:
    return int(layout()["header"]["size"])


def signed_size() -> int:
    return int(layout()["header"]["signed_size"])


@dataclass
class ImageHeader:
    board_id: int
    fw_major: int
    fw_minor: int
    fw_patch: int
    rollback_counter: int
    payload_len: int
    payload_sha256: bytes
    signature: bytes = b"\0" * 64
    key_id: int = 0
    magic: int = field(default_factory=lambda: int(layout()["header"]["magic"]))
    header_version: int = field(default_factory=lambda: int(layout()["header"]["version"]))
    header_size: int = field(default_factory=header_size)
    flags: int = 0
    reserved: bytes = b"\0" * 4

    @property
    def version(self) -> str:
        return f"{self.fw_major}.{self.fw_minor}.{self.fw_patch}"

    @property
    def signed(self) -> bool:
        return any(self.signature)

    def pack(self) -> bytes:
        out = bytearray(header_size())
        for name, f in layout()["fields"].items():
            off, size, kind = int(f["offset"]), int(f["size"]), f["kind"]
            v = getattr(self, name)
            if kind == "bytes":
                b = bytes(v)
                if len(b) != size:
                    raise ImageError(f"header field {name}: {len(b)} bytes, expected {size}")
                out[off:off + size] = b
            else:
                out[off:off + size] = struct.pack("<" + _KIND[kind], int(v))
        return bytes(out)

    @classmethod
    def unpack(cls, raw: bytes) -> ImageHeader:
        if len(raw) < header_size():
            raise ImageError(f"{len(raw)} bytes is shorter than an image header "
                             f"({header_size()} bytes)")
        vals: dict[str, object] = {}
        for name, f in layout()["fields"].items():
            off, size, kind = int(f["offset"]), int(f["size"]), f["kind"]
            chunk = raw[off:off + size]
            vals[name] = bytes(chunk) if kind == "bytes" else struct.unpack(
                "<" + _KIND[kind], chunk)[0]
        return cls(**vals)  # type: ignore[arg-type]


@dataclass
class Image:
    header: ImageHeader
    payload: bytes

    def to_bytes(self) -> bytes:
        return self.header.pack() + self.payload

    def signed_message(self) -> bytes:
        return self.header.pack()[:signed_size()] + self.payload


def board_id_of(board: str) -> int:
    """The board id of a board named in protocols/boards.toml."""
    boards = protocols.load_boards()
    if board not in boards:
        raise ImageError(f"--board {board!r}: unknown board (protocols/boards.toml has: "
                         f"{', '.join(sorted(boards))})")
    return boards[board]


def parse_version(text: str) -> tuple[int, int, int]:
    parts = text.split(".")
    if len(parts) != 3 or not all(p.isdigit() and int(p) < 256 for p in parts):
        raise ImageError(f"version {text!r}: expected X.Y.Z with parts 0..255")
    return int(parts[0]), int(parts[1]), int(parts[2])


def _read_hex_key(path: Path, what: str) -> bytes:
    try:
        return read_hex_key(path, what)
    except SignerError as e:
        raise ImageError(str(e)) from e


def load_signing_key(path: Path) -> nacl.signing.SigningKey:
    return nacl.signing.SigningKey(_read_hex_key(path, "Ed25519 private key"))


def load_verify_key(path: Path) -> nacl.signing.VerifyKey:
    """A public key file, or the public half of a private key file."""
    text = path.read_text() if path.exists() else ""
    if "private" in text.lower() or "signing key" in text.lower():
        return load_signing_key(path).verify_key
    return nacl.signing.VerifyKey(_read_hex_key(path, "Ed25519 public key"))


def key_id(public_key: bytes) -> int:
    """A key's id in image headers and key updates: SHA-256(public key)[0:4], little-endian."""
    if len(public_key) != 32:
        raise ImageError(f"an Ed25519 public key has 32 bytes, not {len(public_key)}")
    return int.from_bytes(hashlib.sha256(public_key).digest()[:4], "little")


def keygen(out: Path, force: bool = False) -> tuple[Path, Path]:
    """Write OUT (private, mode 0600) and OUT.pub; returns both paths."""
    pub = out.with_name(out.name + ".pub")
    for p in (out, pub):
        if p.exists() and not force:
            raise ImageError(f"{p}: exists (pass --force to overwrite)")
    k = nacl.signing.SigningKey.generate()
    fd = os.open(out, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write("# forcehil Ed25519 signing key (private). Keep it out of any repository.\n")
        f.write(k.encode().hex() + "\n")
    pub.write_text("# forcehil Ed25519 public key\n" + k.verify_key.encode().hex() + "\n")
    return out, pub


def build(payload: bytes, version: str, key: nacl.signing.SigningKey | Signer | None,
          board_id: int = DEFAULT_BOARD_ID, rollback_counter: int = 0) -> Image:
    """Wrap a payload into an image; unsigned when key is None."""
    major, minor, patch = parse_version(version)
    hdr = ImageHeader(board_id=board_id, fw_major=major, fw_minor=minor, fw_patch=patch,
                      rollback_counter=rollback_counter, payload_len=len(payload),
                      payload_sha256=hashlib.sha256(payload).digest())
    img = Image(hdr, payload)
    if key is not None:
        sign(img, key)
    return img


def sign(img: Image, key: nacl.signing.SigningKey | Signer) -> Image:
    """Set the header's key id and signature (in place). The signature is checked with
    the signer's public key before it is kept: a signer that answers with anything else
    (a wrong key in the token, a broken command) is an error here, not on the drive."""
    signer: Signer = LocalKeySigner(key) if isinstance(key, nacl.signing.SigningKey) else key
    img.header.key_id = key_id(signer.public_key())
    img.header.signature = b"\0" * 64
    msg = img.signed_message()
    sig = signer.sign(msg)
    verify_signature(signer, msg, sig)
    img.header.signature = sig
    return img


def read(path: Path) -> Image:
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ImageError(f"{path}: cannot read image: {e.strerror}") from e
    try:
        hdr = ImageHeader.unpack(raw)
    except ImageError as e:
        raise ImageError(f"{path}: {e}") from e
    return Image(hdr, raw[header_size():])


@dataclass
class Check:
    name: str
    ok: bool
    detail: str


def verify(img: Image, key: nacl.signing.VerifyKey | None = None,
           board_id: int | None = None) -> list[Check]:
    """Every check the boot stage makes that can be made here."""
    h = img.header
    lay = layout()["header"]
    out = [
        Check("magic", h.magic == lay["magic"], f"0x{h.magic:08X}"),
        Check("header_version", h.header_version == lay["version"]
              and h.header_size == lay["size"], f"{h.header_version} ({h.header_size} bytes)"),
        Check("payload_len", h.payload_len == len(img.payload),
              f"header {h.payload_len}, file {len(img.payload)} bytes"),
        Check("payload_sha256", hashlib.sha256(img.payload).digest() == h.payload_sha256,
              h.payload_sha256.hex()),
        Check("signed", h.signed, "Ed25519" if h.signed else "unsigned (all-zero signature)"),
    ]
    if board_id is not None:
        out.append(Check("board_id", h.board_id == board_id,
                         f"0x{h.board_id:08X} (expected 0x{board_id:08X})"))
    if key is not None and h.signed:
        kid = key_id(key.encode())
        if kid != h.key_id:
            out.append(Check("signature", False, f"signed by key 0x{h.key_id:08X}, the given "
                             f"public key is 0x{kid:08X}"))
            return out
        try:
            key.verify(img.signed_message(), h.signature)
            out.append(Check("signature", True, "valid for the given public key"))
        except nacl.exceptions.BadSignatureError:
            out.append(Check("signature", False, "does not verify with the given public key"))
    return out
