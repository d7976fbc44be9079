"""Errors of the plant emulator; the harness maps them to exit code 2."""

from protocols.errors import ForcehilError


class PlantError(ForcehilError):
    """A plant parameter, state or event that cannot be emulated."""


class RigError(ForcehilError):
    """The rig broke during a run: a part stopped answering or died.

    ``part`` names the part ("firmware", "plant", "bus"), ``tick`` the control tick at
    which it was noticed (None before the first tick).
    """

    def __init__(self, part: str, message: str, tick: int | None = None) -> None:
        super().__init__(message)
        self.part = part
        self.tick = tick
