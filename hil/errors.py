"""The harness's exceptions: one root, a few kinds. The CLI maps all of them to exit 2."""

from __future__ import annotations

from pathlib import Path


class HilError(Exception):
    """Root of every error the harness reports to its user."""


class ScenarioError(HilError):
    """A scenario or suite file that is wrong: names the file, the key and the problem."""

    def __init__(self, path: Path | str, key: str, problem: str) -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        where = f"{self.path}: {key}" if key else self.path
        super().__init__(f"{where}: {problem}")


class RigBrokenError(HilError):
    """The rig could not be started or broke during a run (names the part and the time)."""

    def __init__(self, part: str, message: str, t_s: float | None = None) -> None:
        self.part = part
        self.t_s = t_s
        at = f" at t = {t_s:.4f} s" if t_s is not None else ""
        super().__init__(f"{part}{at}: {message}")


class EnvironmentProblemError(HilError):
    """Something the harness needs is missing on this machine; says what to install."""
