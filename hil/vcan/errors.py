"""Errors raised by :mod:`hil.vcan`."""

from __future__ import annotations

from hil.errors import EnvironmentProblemError


class VcanEnvironmentError(EnvironmentProblemError):
    """No vcan interfaces to be had here; the message says what to install or what failed."""
