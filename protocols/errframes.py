"""SocketCAN's identifier flags and error frames (linux/can.h, linux/can/error.h), as the
trace records them: a frame keeps its EFF/RTR/ERR flags, and an error frame becomes an
event that says what the controller reported (error warning, error passive, bus-off)."""

from __future__ import annotations

EFF_FLAG, RTR_FLAG, ERR_FLAG = 0x80000000, 0x40000000, 0x20000000
FLAGS = EFF_FLAG | RTR_FLAG | ERR_FLAG
EFF_MASK = 0x1FFFFFFF

# error classes in an error frame's identifier
_CLASSES = ((0x001, "TX timeout"), (0x002, "lost arbitration"), (0x004, "controller"),
            (0x008, "protocol violation"), (0x010, "transceiver"), (0x020, "no ACK"),
            (0x040, "bus-off"), (0x080, "bus error"), (0x100, "controller restarted"),
            (0x200, "error counters"))
# data[1] of a controller-class error frame
_CONTROLLER = ((0x01, "RX overflow"), (0x02, "TX overflow"), (0x04, "RX error warning"),
               (0x08, "TX error warning"), (0x10, "RX error passive"),
               (0x20, "TX error passive"), (0x40, "back to error active"))


def split_id(can_id: int) -> tuple[int, bool, bool, bool]:
    """-> identifier, is_extended, is_rtr, is_error."""
    return (can_id & EFF_MASK, bool(can_id & EFF_FLAG), bool(can_id & RTR_FLAG),
            bool(can_id & ERR_FLAG))


def describe_error(can_id: int, data: bytes) -> str:
    """What an error frame says, in words: its classes, and the controller's state."""
    cls = can_id & EFF_MASK
    parts = [name for bit, name in _CLASSES if cls & bit]
    if cls & 0x004 and len(data) > 1:
        parts += [name for bit, name in _CONTROLLER if data[1] & bit]
    if cls & 0x200 and len(data) > 7:
        parts.append(f"TX errors {data[6]}, RX errors {data[7]}")
    return ", ".join(parts) or f"error class 0x{cls:x}"


# what ends a run: the controller left the bus, or it went error passive (its frames may
# no longer reach the drive in time: a lockstep run's numbers would not be the bus's)
BUSOFF_CLASS, CONTROLLER_CLASS = 0x040, 0x004
PASSIVE_BITS = 0x10 | 0x20


def fatal_state(can_id: int, data: bytes) -> str | None:
    """The controller state an error frame reports if it ends a run (bus-off, error
    passive), in words; None for any other error frame (warnings, protocol errors)."""
    cls = can_id & EFF_MASK
    if cls & BUSOFF_CLASS or (cls & CONTROLLER_CLASS and len(data) > 1
                              and data[1] & PASSIVE_BITS):
        return describe_error(can_id, data)
    return None
