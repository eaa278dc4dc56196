"""Errors raised by the CANopen definitions and codecs in :mod:`protocols`.

All derive from the bench's one root (:class:`kernel.errors.BenchError`) and from the matching
builtin, so callers may catch either.
"""

from __future__ import annotations

from kernel.errors import BenchError, LinkError


class CodecError(BenchError, ValueError):
    """A value or a frame does not fit the CANopen encoding."""


class EncodeError(CodecError):
    """A value is out of range (or of the wrong kind) for the field it is to be packed into.

    Raised instead of wrapping silently, as cantools' ``EncodeError``.
    """


class DecodeError(CodecError):
    """A frame or a byte string is malformed: wrong length, unknown command, reserved bits."""


class UnitRangeError(EncodeError):
    """An SI value converts to a drive-unit value outside the range of its CANopen data type."""


class SdoAbortError(LinkError):
    """An SDO transfer was (or must be) aborted with a CiA 301 abort code.

    ``code`` is the 32-bit abort code, ``index`` and ``subindex`` the object concerned.
    """

    def __init__(self, code: int, index: int = 0, subindex: int = 0, detail: str = "") -> None:
        self.code = code
        self.index = index
        self.subindex = subindex
        self.detail = detail
        text = f"SDO abort 0x{code:08X} at 0x{index:04X}:{subindex:02X}"
        super().__init__(f"{text}: {detail}" if detail else text)
