"""Error state of the drive node: objects 0x603F and 0x1001, and the EMCY frames that report it.

A *fault* latches its code in 0x603F and its bits in 0x1001 until a fault reset, which sends
the "error reset" EMCY (code 0x0000). A *transient* error (a malformed RPDO or SYNC) is only
reported: its EMCY carries 0x1001 with the error's bits added, but 0x1001 itself keeps
describing the latched fault (or nothing).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from drive_emulator.od_node import ObjectStore
from drive_emulator.pdo_node import CAN_ID_MASK, COB_ID_NOT_VALID
from protocols.codec import Emcy, encode_emcy
from protocols.error_codes import EmcyCode, ErrorRegister, ManufacturerCode
from protocols.od import Index


@dataclass(frozen=True)
class Fault:
    """A condition that faults the drive: EMCY code, error-register bits, manufacturer bytes;
    ``brake``: the fault reaction 0x605E may brake the axis (False when the drive cannot: no
    feedback to close a loop on, or no SYNC to run its cycle)."""

    code: EmcyCode
    register: ErrorRegister
    manufacturer: bytes
    brake: bool = True


def manufacturer_bytes(code: ManufacturerCode, detail: bytes = b"") -> bytes:
    """The 5 manufacturer bytes of this drive's EMCY: condition code, then 4 bytes of detail."""
    return bytes((code,)) + detail[:4].ljust(4, b"\x00")


def detail_int32(value: int) -> bytes:
    """EMCY detail: one INTEGER32 (saturated), little-endian."""
    return struct.pack("<i", max(-(1 << 31), min((1 << 31) - 1, value)))


def detail_uint16(value: int) -> bytes:
    """EMCY detail: one UNSIGNED16 (saturated), little-endian."""
    return struct.pack("<H", max(0, min(0xFFFF, value)))


class ErrorState:
    """Keeps 0x603F/0x1001 in ``store`` and builds the EMCY frames (COB-ID from 0x1014)."""

    def __init__(self, store: ObjectStore) -> None:
        self._store = store

    @property
    def error_code(self) -> int:
        """Latched error code 0x603F (0 = none)."""
        return self._store.get_int(Index.ERROR_CODE)

    def emcy_cob_id(self) -> int | None:
        """The EMCY COB-ID from 0x1014, or None when bit 31 disables EMCY."""
        raw = self._store.get_int(Index.COB_ID_EMCY)
        return None if raw & COB_ID_NOT_VALID else raw & CAN_ID_MASK

    def latch(self, code: EmcyCode, register: ErrorRegister, manufacturer: bytes) -> bytes:
        """Record a fault; return the EMCY data that reports it."""
        value = int(register | ErrorRegister.GENERIC)
        self._store.put(Index.ERROR_CODE, 0, int(code))
        self._store.put(Index.ERROR_REGISTER, 0, value)
        return encode_emcy(Emcy(int(code), value, manufacturer))

    def transient(self, code: EmcyCode, register: ErrorRegister, manufacturer: bytes) -> bytes:
        """EMCY data for an error that does not latch (0x1001 is left as it is)."""
        value = self._store.get_int(Index.ERROR_REGISTER) | int(register | ErrorRegister.GENERIC)
        return encode_emcy(Emcy(int(code), value, manufacturer))

    def clear(self) -> bytes:
        """Fault reset: clear 0x603F and 0x1001; return the error-reset EMCY data."""
        self._store.put(Index.ERROR_CODE, 0, int(EmcyCode.NO_ERROR))
        self._store.put(Index.ERROR_REGISTER, 0, 0)
        return encode_emcy(Emcy(int(EmcyCode.NO_ERROR), 0))
