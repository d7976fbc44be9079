"""The Python plant emulator: physics, the lockstep tick loop over SocketCAN."""

__version__ = "0.1.0"
