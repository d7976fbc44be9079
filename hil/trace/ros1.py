"""The fixed-layout ROS 1 messages of the per-tick topics: schema text, numpy layout,
decoding. ROS 1 serialization is the fields little-endian back to back, a string as a
uint32 length and its bytes, a fixed array as its elements: with the frame's ``frame_id``
(the bus name) fixed per file, every message of a topic has one layout, so a block of
them is one numpy structured array."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hil.trace.format import (
    DRIVE_STATE_UNKNOWN,
    FRAME_ROS1_FIELDS,
    FRAME_SCHEMA_NAME,
    HEADER_ROS1,
    TELEMETRY_ROS1_FIELDS,
    TELEMETRY_SCHEMA_NAME,
    TRUTH_ROS1_FIELDS,
    TRUTH_SCHEMA_NAME,
)

_NUMPY = {"bool": "u1", "uint8": "u1", "int32": "<i4", "uint32": "<u4", "int64": "<i8",
          "float64": "<f8"}
_SEPARATOR = "=" * 80 + "\n"


def schema_text(fields: Sequence[tuple[str, str]]) -> str:
    """The ros1msg schema: the definition, then each nested type's (gendeps --cat)."""
    text = "".join(f"{t} {n}\n" for n, t in fields)
    if any(t == "Header" for _, t in fields):
        text += _SEPARATOR + HEADER_ROS1
    return text


def frame_dtype(bus: str) -> np.dtype:
    n = len(bus.encode())
    return np.dtype([("seq", "<u4"), ("sec", "<u4"), ("nsec", "<u4"), ("frame_id_len", "<u4"),
                     ("frame_id", f"S{n}"), ("id", "<u4"), ("is_rtr", "u1"),
                     ("is_extended", "u1"), ("is_error", "u1"), ("dlc", "u1"),
                     ("data", "u1", (8,))])


def flat_dtype(fields: Sequence[tuple[str, str]]) -> np.dtype:
    return np.dtype([(n, _NUMPY[t]) for n, t in fields])


TRUTH_DTYPE = flat_dtype(TRUTH_ROS1_FIELDS)
TELEMETRY_DTYPE = flat_dtype(TELEMETRY_ROS1_FIELDS)
FRAME_SCHEMA_TEXT = schema_text(FRAME_ROS1_FIELDS)
TRUTH_SCHEMA_TEXT = schema_text(TRUTH_ROS1_FIELDS)
TELEMETRY_SCHEMA_TEXT = schema_text(TELEMETRY_ROS1_FIELDS)
SCHEMA_TEXTS = {FRAME_SCHEMA_NAME: FRAME_SCHEMA_TEXT, TRUTH_SCHEMA_NAME: TRUTH_SCHEMA_TEXT,
                TELEMETRY_SCHEMA_NAME: TELEMETRY_SCHEMA_TEXT}


def _frame_dtype_of(first: bytes) -> np.dtype:
    # the frame_id length is in the message itself (bytes 12..16)
    n = int.from_bytes(first[12:16], "little")
    return frame_dtype("x" * n)


def decode_many(schema_name: str, datas: Sequence[bytes]) -> list[dict[str, Any]]:
    """ROS 1 messages of one of the fixed layouts as the dicts their JSON form gives.

    ValueError if a message does not have the layout (length or frame_id size).
    """
    if not datas:
        return []
    if schema_name == FRAME_SCHEMA_NAME:
        dt = _frame_dtype_of(datas[0])
    elif schema_name == TRUTH_SCHEMA_NAME:
        dt = TRUTH_DTYPE
    elif schema_name == TELEMETRY_SCHEMA_NAME:
        dt = TELEMETRY_DTYPE
    else:
        raise ValueError(f"no fixed ROS 1 layout for schema {schema_name!r}")
    bad = next((i for i, d in enumerate(datas) if len(d) != dt.itemsize), None)
    if bad is not None:
        raise ValueError(f"message {bad} has {len(datas[bad])} bytes, the {schema_name} "
                         f"layout {dt.itemsize}")
    a = np.frombuffer(b"".join(datas), dtype=dt)
    if schema_name == FRAME_SCHEMA_NAME:
        sec, nsec, fid = a["sec"].tolist(), a["nsec"].tolist(), a["frame_id"].tolist()
        ids, dlc, data = a["id"].tolist(), a["dlc"].tolist(), a["data"].tolist()
        rtr, ext, err = (a[k].astype(bool).tolist() for k in ("is_rtr", "is_extended",
                                                               "is_error"))
        return [{"header": {"stamp": {"sec": sec[i], "nsec": nsec[i]},
                            "frame_id": fid[i].decode()},
                 "id": ids[i], "is_rtr": rtr[i], "is_extended": ext[i], "is_error": err[i],
                 "dlc": dlc[i], "data": data[i][:dlc[i]]} for i in range(len(a))]
    cols = {n: a[n].tolist() for n in dt.names or ()}
    if "in_contact" in cols:
        cols["in_contact"] = [bool(v) for v in cols["in_contact"]]
    names = list(cols)
    rows = [dict(zip(names, vals, strict=True)) for vals in zip(*cols.values(), strict=True)]
    if "drive_state" in cols:
        for r in rows:
            if r["drive_state"] == DRIVE_STATE_UNKNOWN:
                del r["drive_state"]
    return rows
