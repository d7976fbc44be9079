"""The root of every error forcehil raises on purpose, in every layer (protocols, the
plant emulator, the harness): one ``except ForcehilError`` catches them all, and each
layer's kinds (PlantError, RigError, HilError and its family) derive from it, so no layer
translates another's errors just to give them a common type."""

from __future__ import annotations


class ForcehilError(Exception):
    """Root of the project's own errors; the message is meant for the user."""
