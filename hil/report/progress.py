"""A one-line progress bar for long suites; plain lines where stderr is not a terminal."""

from __future__ import annotations

import shutil
import sys
import time
from typing import TextIO

DETAIL_EVERY_S = 5.0


class Progress:
    """``Progress(total, label)``; ``update(done, text)`` after each step; ``close()``.

    On a TTY the bar redraws in place; otherwise (CI logs) each update is one plain line,
    since carriage returns turn a log into one unreadable line.
    """

    def __init__(self, total: int, label: str = "", stream: TextIO | None = None) -> None:
        self.total = max(0, int(total))
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done = 0
        self._t0 = time.monotonic()
        self._closed = False
        self._width = 0
        self._last_detail = time.monotonic()

    def _eta(self) -> str:
        if not self.done or self.done >= self.total:
            return ""
        left = (time.monotonic() - self._t0) / self.done * (self.total - self.done)
        return f" eta {int(left // 60)}:{int(left % 60):02d}"

    def line(self, text: str = "") -> str:
        head = f"{self.label} " if self.label else ""
        count = f"{self.done}/{self.total}"
        if not self.tty:
            return f"{head}[{count}] {text}".rstrip()
        cols = shutil.get_terminal_size((80, 20)).columns
        frac = self.done / self.total if self.total else 1.0
        tail = f" {count}{self._eta()} {text}"
        bar_w = max(10, min(40, cols - len(head) - len(tail) - 3))
        fill = round(frac * bar_w)
        s = f"{head}[{'#' * fill}{'.' * (bar_w - fill)}]{tail}"
        return s[:cols - 1]

    def update(self, done: int, text: str = "") -> None:
        if self._closed:
            return
        self.done = max(0, min(int(done), self.total))
        s = self.line(text)
        if self.tty:
            pad = " " * max(0, self._width - len(s))
            self.stream.write("\r" + s + pad)
            self._width = len(s)
        else:
            self.stream.write(s + "\n")
        self.stream.flush()

    def detail(self, text: str) -> None:
        """Within a step (a run's ticks): redrawn at most 5 times a second on a terminal,
        one plain line every DETAIL_EVERY_S elsewhere, so a CI log shows a long run moving."""
        if self._closed:
            return
        now = time.monotonic()
        if now - self._last_detail < (0.2 if self.tty else DETAIL_EVERY_S):
            return
        self._last_detail = now
        self.update(self.done, text)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
