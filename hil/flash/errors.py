"""Flashing errors: one class per failure, each with its own exit code (README, Flashing)."""

from __future__ import annotations

from hil.errors import HilError


class FlashError(HilError):
    """Base: a flash or parameter operation failed; the message names the step."""

    exit_code = 20


class ImageRejectedError(FlashError):
    """The image is refused (locally before anything is erased, or by the drive)."""

    exit_code = 10


class UnsignedImageError(ImageRejectedError):
    exit_code = 10


class BadSignatureError(ImageRejectedError):
    exit_code = 11


class WrongBoardError(ImageRejectedError):
    exit_code = 12


class RollbackRefusedError(ImageRejectedError):
    exit_code = 13


class ImageTooLargeError(ImageRejectedError):
    exit_code = 14


class CorruptImageError(ImageRejectedError):
    exit_code = 15


class UnknownKeyError(ImageRejectedError):
    """Signed by a key the drive does not trust (its key id is not among the drive's)."""

    exit_code = 16


class RevokedKeyError(ImageRejectedError):
    """Signed by a key the drive has revoked."""

    exit_code = 17


class KeyUpdateRefusedError(FlashError):
    """A key update the drive refused (stale, forged, unknown signer, last key)."""

    exit_code = 18


class NoResponseError(FlashError):
    """The drive did not answer in time."""

    exit_code = 20


class NegativeResponseError(FlashError):
    """An unexpected UDS negative response."""

    exit_code = 21

    def __init__(self, message: str, nrc: int) -> None:
        super().__init__(message)
        self.nrc = nrc


class SecurityDeniedError(FlashError):
    exit_code = 22


class NotUpdatedError(FlashError):
    """After the reset the drive does not run the new image (it rolled back)."""

    exit_code = 23


class ProgrammingFailureError(FlashError):
    """The drive could not erase or write its flash."""

    exit_code = 24
