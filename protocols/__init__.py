"""The single source of truth for forcehil's wire formats.

Files here are data read by both sides: the CAN database (``forcehil.dbc``), the E2E
protection of the control frames (``e2e.toml``, ``e2e.py``), the drive parameter table
(``params.toml``) and shared test vectors (``vectors/``). The firmware's
C codec and parameter table are generated from them by ``codegen.py``.
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass
from pathlib import Path

import cantools

HERE = Path(__file__).resolve().parent
DBC_PATH = HERE / "forcehil.dbc"
PARAMS_PATH = HERE / "params.toml"
IMAGE_PATH = HERE / "image.toml"
UDS_PATH = HERE / "uds.toml"
BOARDS_PATH = HERE / "boards.toml"
VECTORS_DIR = HERE / "vectors"

# Identifiers in the DBC are those of node 1; node n uses identifier - 1 + n.
# Worst-case length on the wire of a classic frame with an 11-bit id and 8 data bytes:
# 111 bits with the interframe space, plus up to 24 stuff bits.
CLASSIC_FRAME_MAX_BITS = 135
NODE_ID_MIN = 1
NODE_ID_MAX = 15


@dataclass(frozen=True)
class ParamDef:
    name: str
    did: int
    kind: str  # "float" or "int"
    unit: str
    min: float
    max: float
    default: float
    doc: str

    def check(self, value: object) -> str | None:
        """Return why ``value`` is not acceptable for this parameter, or None."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"must be a number, got {type(value).__name__} {value!r}"
        if self.kind == "int" and not float(value).is_integer():
            return f"must be a whole number, got {value!r}"
        if value != value:  # NaN
            return "must be a number, got NaN"
        if not (self.min <= value <= self.max):
            unit = f" {self.unit}" if self.unit else ""
            return f"{value!r} is out of range [{self.min:g}, {self.max:g}]{unit}"
        return None


@functools.cache
def load_db() -> cantools.database.can.Database:
    db = cantools.database.load_file(str(DBC_PATH))
    assert isinstance(db, cantools.database.can.Database)
    return db


@functools.cache
def load_params() -> dict[str, ParamDef]:
    with PARAMS_PATH.open("rb") as f:
        raw = tomllib.load(f)
    out: dict[str, ParamDef] = {}
    for name, d in raw.items():
        out[name] = ParamDef(
            name=name,
            did=int(d["did"]),
            kind=str(d["kind"]),
            unit=str(d["unit"]),
            min=float(d["min"]),
            max=float(d["max"]),
            default=float(d["default"]),
            doc=str(d["doc"]),
        )
    return out


def frame_id(message: str, node_id: int) -> int:
    """CAN identifier of ``message`` for drive ``node_id``."""
    if not NODE_ID_MIN <= node_id <= NODE_ID_MAX:
        raise ValueError(f"node id {node_id} is out of range [{NODE_ID_MIN}, {NODE_ID_MAX}]")
    return load_db().get_message_by_name(message).frame_id - 1 + node_id


@functools.cache
def load_image_layout() -> dict:
    """protocols/image.toml: {"header": {...}, "fields": {name: {offset, size, kind, doc}}}."""
    with IMAGE_PATH.open("rb") as f:
        return tomllib.load(f)


@functools.cache
def load_uds() -> dict:
    """protocols/uds.toml: UDS identifiers, routines, security, timing, verdict codes."""
    with UDS_PATH.open("rb") as f:
        return tomllib.load(f)


@functools.cache
def drive_states() -> dict[str, int]:
    """The drive's states by name (BOOT, IDLE, ENABLED, FAULT): the DBC's value table."""
    sig = load_db().get_message_by_name("ACTUATION").get_signal_by_name("state")
    return {str(name): int(value) for value, name in (sig.choices or {}).items()}


@functools.cache
def fault_codes() -> dict[int, str]:
    """STATUS.fault_code's value table in the DBC: code -> name."""
    sig = load_db().get_message_by_name("STATUS").get_signal_by_name("fault_code")
    return {int(k): str(v) for k, v in (sig.choices or {}).items()}


def load_boards() -> dict[str, int]:
    """protocols/boards.toml: board name -> the board id an image for it carries."""
    with open(BOARDS_PATH, "rb") as f:
        return {name: int(b["board_id"]) for name, b in tomllib.load(f)["boards"].items()}


@functools.cache
def tick_bits() -> int:
    """Width of the tick counter that SENSOR and ACTUATION carry (the DBC's, both equal)."""
    db = load_db()
    widths = {db.get_message_by_name(m).get_signal_by_name("tick").length
              for m in ("SENSOR", "ACTUATION")}
    if len(widths) != 1:
        raise ValueError(f"SENSOR.tick and ACTUATION.tick differ in width: {sorted(widths)}")
    return widths.pop()


def tick_mask() -> int:
    """The tick counter's wrap: tick numbers on the wire are ``k & tick_mask()``."""
    return (1 << tick_bits()) - 1
