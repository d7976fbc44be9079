"""The bus listener's spool: the file can_spool (firmware_c/tools/can_spool.c) writes,
read as it grows.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from plant_emulator.errors import RigError

# can_spool's file: a header, then fixed-size records (layout in can_spool.c)
SPOOL_MAGIC = b"FHSPOOL1"
SPOOL_HEAD = struct.Struct("<8sQ")
SPOOL_REC = np.dtype([("ts", "<u8"), ("can_id", "<u4"), ("drops", "<u4"), ("len", "u1"),
                      ("kind", "u1"), ("pad", "V6"), ("data", "V8")])
SPOOL_END = 1


def spool_tool() -> Path:
    """The bus listener executable (built with the firmware)."""
    from hil.firmware import BUILD_DIR
    return BUILD_DIR / "can_spool"


class SpoolReader:
    """The records can_spool writes to its file, read as they come (or all at once)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._f = path.open("rb")
        head = self._f.read(SPOOL_HEAD.size)
        if len(head) < SPOOL_HEAD.size:
            self._f.close()
            raise RigError("recorder", f"{path}: not a can_spool file ({len(head)} bytes)")
        magic, self.start_ns = SPOOL_HEAD.unpack(head)
        if magic != SPOOL_MAGIC:
            self._f.close()
            raise RigError("recorder", f"{path}: not a can_spool file (magic {magic!r})")
        self._buf = b""
        self.frames = 0
        self.drops = 0
        self.ended = False
        self.last_ns = 0  # kernel receive time of the last frame read

    def read(self, max_records: int | None = None) -> np.ndarray:
        """The frame records spooled since the last call (the end record is noted)."""
        size = SPOOL_REC.itemsize
        if self.ended:
            return np.zeros(0, SPOOL_REC)
        self._buf += self._f.read(-1 if max_records is None
                                  else max(0, max_records * size - len(self._buf)))
        n = len(self._buf) // size
        if max_records is not None:
            n = min(n, max_records)
        if n == 0:
            return np.zeros(0, SPOOL_REC)
        recs = np.frombuffer(self._buf[:n * size], SPOOL_REC)
        self._buf = self._buf[n * size:]
        end = recs["kind"] == SPOOL_END
        if end.any():
            self.ended = True
            first = int(np.argmax(end))
            last = recs[first]
            recs = recs[:first]
            self.drops = max(self.drops, int(last["drops"]))
            if int(last["can_id"]) != (self.frames + len(recs)) & 0xFFFFFFFF:
                raise RigError("recorder", f"{self.path}: the listener wrote "
                               f"{int(last['can_id'])} frames, the file holds fewer")
        if len(recs):
            self.drops = max(self.drops, int(recs["drops"].max()))
            self.last_ns = int(recs["ts"][-1])
        self.frames += len(recs)
        return recs

    def close(self) -> None:
        self._f.close()


