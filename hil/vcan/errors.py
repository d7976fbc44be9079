"""Errors raised by :mod:`hil.vcan`."""

from __future__ import annotations


class VcanEnvironmentError(RuntimeError):
    """The machine cannot provide vcan interfaces; the message says what to install or what failed."""
