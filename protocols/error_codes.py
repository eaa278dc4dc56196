"""Emergency error codes (CiA 301 table 21, CiA 402 annex) and error register bits.

Only the codes this bench uses or may meet are listed; the high byte names the family
(``0x81xx`` communication, ``0x82xx`` protocol, ``0x86xx`` positioning controller, ...).
"""

from __future__ import annotations

from enum import IntEnum, IntFlag


class EmcyCode(IntEnum):
    """The 16-bit error code of an EMCY message and of object 0x603F."""

    NO_ERROR = 0x0000  # error reset or no error
    GENERIC = 0x1000
    SOFTWARE_PARAMETER_ERROR = 0x6320  # an RPDO carried a value the object refuses
    SENSOR = 0x7300  # the plant reported a non-finite value
    COMMUNICATION = 0x8100  # generic communication error (used for SYNC loss)
    CAN_OVERRUN = 0x8110
    CAN_ERROR_PASSIVE = 0x8120
    HEARTBEAT_ERROR = 0x8130  # life guard or heartbeat error
    RECOVERED_FROM_BUS_OFF = 0x8140
    PROTOCOL_ERROR = 0x8200
    PDO_LENGTH_ERROR = 0x8210  # PDO not processed due to length error
    PDO_LENGTH_EXCEEDED = 0x8220
    UNEXPECTED_SYNC_LENGTH = 0x8240
    RPDO_TIMEOUT = 0x8250
    FOLLOWING_ERROR = 0x8611
    REFERENCE_LIMIT = 0x8612  # position beyond the software position limits 0x607D


class ErrorRegister(IntFlag):
    """Bits of object 0x1001, also sent as byte 2 of every EMCY message."""

    GENERIC = 0x01
    CURRENT = 0x02
    VOLTAGE = 0x04
    TEMPERATURE = 0x08
    COMMUNICATION = 0x10
    DEVICE_PROFILE = 0x20
    MANUFACTURER = 0x80


class ManufacturerCode(IntEnum):
    """Byte 3 of this drive's EMCY messages: which condition raised it (bytes 4..7 are detail)."""

    NONE = 0x00
    SYNC_LOSS = 0x01  # detail: missed SYNC periods, UNSIGNED16
    FEEDBACK_NOT_FINITE = 0x02  # the plant reported a NaN or infinite value
    POSITION_ABOVE_MAX = 0x03  # detail: position actual value [counts], INTEGER32
    POSITION_BELOW_MIN = 0x04  # detail: position actual value [counts], INTEGER32
    RPDO_LENGTH = 0x05  # detail: PDO number, received length, expected length (3 bytes)
    SYNC_LENGTH = 0x06  # detail: received SYNC length
    RPDO_VALUE = 0x07  # detail: index UNSIGNED16, subindex UNSIGNED8
    HEARTBEAT_LOST = 0x08  # detail: the producer's node id, its heartbeat time [ms] UNSIGNED16
    RPDO_DEADLINE = 0x09  # detail: PDO number, its event timer [ms] UNSIGNED16
    NMT_STATE_CHANGE = 0x0A  # detail: the NMT command specifier that left OPERATIONAL
