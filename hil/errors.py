"""The harness's exceptions: a few kinds under the project's one root
(protocols.errors.ForcehilError). The CLI maps all of them to exit 2 unless they carry an
exit_code of their own."""

from __future__ import annotations

from pathlib import Path

from protocols.errors import ForcehilError


class HilError(ForcehilError):
    """An error of the harness (hil), reported to its user."""


class ScenarioError(HilError):
    """A scenario or suite file that is wrong: names the file, the key and the problem."""

    def __init__(self, path: Path | str, key: str, problem: str) -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        where = f"{self.path}: {key}" if key else self.path
        super().__init__(f"{where}: {problem}")


class RunError(HilError):
    """A run could not start or finish because a part of the rig broke (names the part and
    the run's time; the plant emulator's RigError names the tick)."""

    def __init__(self, part: str, message: str, t_s: float | None = None, *,
                 exit_code: int | None = None) -> None:
        self.part = part
        self.t_s = t_s
        if exit_code is not None:  # a failure with an exit code of its own (hil.run)
            self.exit_code = exit_code
        at = f" at t = {t_s:.4f} s" if t_s is not None else ""
        super().__init__(f"{part}{at}: {message}")


class EnvironmentProblemError(HilError):
    """Something the harness needs is missing on this machine; says what to install."""
