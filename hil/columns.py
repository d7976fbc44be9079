"""Per-tick columns of a run, in memory or in .npy files of the run folder.

A run's per-tick record grows with its duration; kept in files mapped into memory, its
pages are the page cache's (written back and dropped by the kernel as it needs), not the
process's own, so a run of any length takes a bounded amount of anonymous memory. Work
on such columns goes chunk by chunk (CHUNK_TICKS at a time), and every operation is
element by element, so the numbers are those of one operation on the whole column.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

# 1 Mi ticks (100 s at 10 kHz) a chunk: 8 MiB for a float64 column
CHUNK_TICKS = 1 << 20
# the trace writer holds some 2 kB a tick of a block while it writes it: 64 Ki ticks
TRACE_CHUNK_TICKS = 1 << 16


def chunks(n: int, trace: bool = False) -> list[slice]:
    """[0, n) in slices of CHUNK_TICKS, or TRACE_CHUNK_TICKS for the trace's blocks."""
    step = TRACE_CHUNK_TICKS if trace else CHUNK_TICKS
    return [slice(a, min(a + step, n)) for a in range(0, n, step)]


# a run of at most this many ticks (13 s at 10 kHz) keeps its columns in memory: some 250 B
# a tick, 30 MiB at most; files would cost it more than it saves (~10 ms a run)
IN_MEMORY_TICKS = 1 << 17


def for_run(folder: Path, n_ticks: int) -> Columns:
    """The columns of a run of n_ticks: in files in ``folder`` if it is long."""
    return Columns(folder if n_ticks > IN_MEMORY_TICKS else None)


class Columns:
    """Where a run's columns live: ``folder`` None keeps them in memory."""

    def __init__(self, folder: Path | None = None) -> None:
        self.folder = folder
        self._n = 0
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)

    def zeros(self, shape: int | tuple[int, ...], dtype: type | str = float) -> np.ndarray:
        if self.folder is None:
            return np.zeros(shape, dtype=dtype)
        self._n += 1
        return np.lib.format.open_memmap(self.folder / f"c{self._n}.npy", mode="w+",
                                         dtype=np.dtype(dtype),
                                         shape=(shape,) if isinstance(shape, int) else shape)

    def fill(self, n: int, dtype: type | str, part: Callable[[slice], np.ndarray]
             ) -> np.ndarray:
        """A column of n values, ``part(s)`` giving those of the ticks in slice s."""
        if self.folder is None:
            return np.asarray(part(slice(0, n)), dtype=dtype)
        out = self.zeros(n, dtype)
        for s in chunks(n):
            out[s] = part(s)
        return out

    def remove(self) -> None:
        """Delete the files; columns still mapped stay readable until dropped (POSIX)."""
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)


def all_finite(x: np.ndarray) -> bool:
    return all(bool(np.all(np.isfinite(x[s]))) for s in chunks(len(x)))


def increasing(t: np.ndarray) -> bool:
    """Strictly increasing (a chunk's first value against the last one before it too)."""
    for s in chunks(len(t)):
        a = max(s.start - 1, 0)
        if not np.all(np.diff(t[a:s.stop]) > 0):
            return False
    return True
