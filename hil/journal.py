"""The run's journal: every message the harness sends its recorder, on disk beside the trace.

The recorder (hil/recorder.py) writes the MCAP at its own pace, niced, and may lag the
run by many seconds; a recorder killed meanwhile leaves an empty or cut trace. The
journal and the bus listener's spool together hold everything the trace is made of, so
`hil.recorder.rebuild` writes the whole trace anew from them: the harness does so when its
recorder died, `hil trace recover` when the harness died too. Both files are removed once
the trace is finished.

Layout: the magic, then records, each a u32 length of a JSON header, the header, and the
payload it announces (a block's columns as raw little-endian arrays). A record cut by a
crash is dropped on reading; everything before it is kept. No pickle: a journal may come
from someone else's run folder.
"""

from __future__ import annotations

import base64
import json
import struct
import sys
from array import array
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from plant_emulator.lockstep import TickRecord

MAGIC = b"FHJRNL1\n"
_LEN = struct.Struct("<I")
# array typecodes of the TickRecord columns; anything not listed is a float column
_INT_COLUMNS = {"tick": "q", "latency_ns": "q", "drive_state": "q", "wall_ns": "q",
                "in_contact": "B"}
_COLUMNS = tuple(TickRecord.__dataclass_fields__)


def journal_path(trace: Path) -> Path:
    return trace.with_suffix(".journal")


def spool_path(trace: Path) -> Path:
    return trace.with_suffix(".spool")


class JournalWriter:
    def __init__(self, path: Path, init: dict[str, Any]) -> None:
        self.path = path
        self._f: IO[bytes] = path.open("wb")
        self._f.write(MAGIC)
        attachments = {k: base64.b64encode(v).decode() for k, v in init["attachments"].items()}
        self._put({"kind": "init", **init, "attachments": attachments})

    def _put(self, head: dict[str, Any], payload: bytes = b"") -> None:
        h = json.dumps({**head, "payload": len(payload)}, separators=(",", ":")).encode()
        # one write a record: a crash cuts at most the last one
        self._f.write(_LEN.pack(len(h)) + h + payload)
        self._f.flush()

    def write(self, msg: tuple[Any, ...]) -> None:
        """One message of RecorderProcess's protocol (kind first)."""
        if msg[0] != "block":
            self._put({"kind": msg[0], "args": list(msg[1:])})
            return
        r: TickRecord = msg[2]
        cols, parts = [], []
        for name in _COLUMNS:
            a = array(_INT_COLUMNS.get(name, "d"), getattr(r, name))
            if sys.byteorder != "little":
                a.byteswap()
            cols.append([name, a.typecode, len(a)])
            parts.append(a.tobytes())
        self._put({"kind": "block", "cols": cols}, b"".join(parts))

    def close(self) -> None:
        self._f.close()


def read_journal(path: Path) -> Iterator[tuple[Any, ...]]:
    """The messages of a journal in order, ("init", kwargs) first; stops at a cut record."""
    with path.open("rb") as f:
        data = f.read()
    if data[:len(MAGIC)] != MAGIC:
        raise ValueError(f"{path}: not a forcehil journal (magic {data[:len(MAGIC)]!r})")
    pos = len(MAGIC)
    while pos + _LEN.size <= len(data):
        (n,) = _LEN.unpack_from(data, pos)
        h_end = pos + _LEN.size + n
        if h_end > len(data):
            return
        head = json.loads(data[pos + _LEN.size:h_end])
        end = h_end + int(head["payload"])
        if end > len(data):
            return
        pos = end
        kind = head["kind"]
        if kind == "init":
            init = {k: v for k, v in head.items() if k not in ("kind", "payload")}
            init["attachments"] = {k: base64.b64decode(v)
                                   for k, v in init["attachments"].items()}
            yield ("init", init)
        elif kind == "block":
            r, off = TickRecord(), h_end
            for name, code, count in head["cols"]:
                a = array(code)
                size = a.itemsize * count
                a.frombytes(data[off:off + size])
                if sys.byteorder != "little":
                    a.byteswap()
                off += size
                col = a.tolist()
                setattr(r, name, [bool(x) for x in col] if name == "in_contact" else col)
            yield ("block", [], r)
        else:
            yield (kind, *head["args"])
