"""What an emergency error code means, in words: the codes of :mod:`protocols.error_codes` by
name, any other by its family (CiA 301 table 21; the ``0x84xx``..``0x86xx`` families and the
two ``0x861x`` codes from CiA 402), so that a drive fault is reported as ``0x8612 position limit
(reference limit, beyond the software position limits 0x607D)``, not as a bare number."""

from __future__ import annotations

from typing import Final

from protocols.error_codes import EmcyCode

__all__ = ["emcy_meaning", "emcy_text"]

_CODES: Final[dict[int, str]] = {
    EmcyCode.NO_ERROR: "no error (error reset)",
    EmcyCode.GENERIC: "generic error",
    EmcyCode.SOFTWARE_PARAMETER_ERROR: "software parameter error (an RPDO carried a value the "
    "object refuses)",
    EmcyCode.SENSOR: "sensor error (the position or velocity feedback is not a finite value)",
    EmcyCode.COMMUNICATION: "communication error (on this bench's drive: SYNC lost)",
    EmcyCode.CAN_OVERRUN: "CAN overrun (frames lost)",
    EmcyCode.CAN_ERROR_PASSIVE: "CAN controller in error passive mode",
    EmcyCode.HEARTBEAT_ERROR: "heartbeat or life guard error (the master fell silent)",
    EmcyCode.RECOVERED_FROM_BUS_OFF: "recovered from bus off",
    EmcyCode.PROTOCOL_ERROR: "protocol error",
    EmcyCode.PDO_LENGTH_ERROR: "PDO not processed: length error",
    EmcyCode.PDO_LENGTH_EXCEEDED: "PDO length exceeded",
    EmcyCode.UNEXPECTED_SYNC_LENGTH: "unexpected SYNC data length",
    EmcyCode.RPDO_TIMEOUT: "RPDO timeout (the cyclic command stopped arriving)",
    EmcyCode.FOLLOWING_ERROR: "following error",
    EmcyCode.REFERENCE_LIMIT: "position limit (reference limit, beyond the software position "
    "limits 0x607D)",
}
"""The codes this bench names (:class:`protocols.error_codes.EmcyCode`)."""

_FAMILIES: Final[tuple[tuple[int, int, str], ...]] = (
    # (mask, value, meaning), most specific first
    (0xFF00, 0x8100, "communication error"),
    (0xFF00, 0x8200, "protocol error"),
    (0xFF00, 0x8400, "velocity or speed controller error"),
    (0xFF00, 0x8500, "position controller error"),
    (0xFF00, 0x8600, "positioning controller error"),
    (0xFF00, 0xFF00, "device-specific error"),
    (0xF000, 0x1000, "generic error"),
    (0xF000, 0x2000, "current error"),
    (0xF000, 0x3000, "voltage error"),
    (0xF000, 0x4000, "temperature error"),
    (0xF000, 0x5000, "device hardware error"),
    (0xF000, 0x6000, "device software error"),
    (0xF000, 0x7000, "additional modules error"),
    (0xF000, 0x8000, "monitoring error"),
    (0xF000, 0x9000, "external error"),
    (0xF000, 0xF000, "additional functions error"),
)
"""The families of CiA 301 table 21 (and CiA 402's controller families)."""


def emcy_meaning(code: int) -> str:
    """What the 16-bit EMCY error ``code`` means (its family for a code not named here)."""
    named = _CODES.get(code)
    if named is not None:
        return named
    for mask, value, meaning in _FAMILIES:
        if code & mask == value:
            return meaning
    return "unknown error code"


def emcy_text(code: int) -> str:
    """``0x8612 position limit (...)``: the code in hex and its meaning."""
    return f"0x{code:04X} {emcy_meaning(code)}"
