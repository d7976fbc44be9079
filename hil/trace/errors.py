"""Errors of the trace commands; the CLI exits with 2 for them (unreadable input)."""

from __future__ import annotations

from pathlib import Path

from hil.errors import HilError


class TraceError(HilError):
    """A trace that cannot be used for what was asked: names the file and the problem."""

    def __init__(self, path: Path | str, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class TraceUnreadableError(TraceError):
    """Not an MCAP file at all, or not readable."""
