"""Errors raised by :mod:`hil.vcan`."""

from __future__ import annotations


class VcanEnvironmentError(RuntimeError):
    """No vcan interfaces to be had here; the message says what to install or what failed."""
