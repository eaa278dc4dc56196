"""Pure, strict encoders and decoders for the CANopen frames of CiA 301.

Every function maps values to the bytes of one CAN frame's data field or back; none touches a
bus. Out-of-range values raise :class:`~protocols.errors.EncodeError` (nothing wraps), malformed
data raise :class:`~protocols.errors.DecodeError`. COB-IDs of the pre-defined connection set are
given by :func:`cob_id`.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

from protocols.datatypes import DataType, Value
from protocols.errors import DecodeError, EncodeError

# -- object values ---------------------------------------------------------------------------


def encode_value(data_type: DataType, value: Value) -> bytes:
    """Encode one object value little-endian as CiA 301 does.

    Integers must lie in the type's range; VISIBLE_STRING takes ``str`` (ASCII only) and
    OCTET_STRING/DOMAIN take ``bytes``.
    """
    if data_type.is_integral:
        if isinstance(value, bool) or not isinstance(value, int):
            raise EncodeError(f"{data_type.name} needs an int, got {value!r}")
        low, high = data_type.value_range
        if not low <= value <= high:
            raise EncodeError(f"{value} is outside {data_type.name} [{low}, {high}]")
        size = data_type.size
        assert size is not None
        return value.to_bytes(size, "little", signed=data_type.is_signed)
    if data_type is DataType.VISIBLE_STRING:
        if not isinstance(value, str):
            raise EncodeError(f"VISIBLE_STRING needs a str, got {value!r}")
        try:
            return value.encode("ascii")
        except UnicodeEncodeError as err:
            raise EncodeError(f"VISIBLE_STRING must be ASCII, got {value!r}") from err
    if not isinstance(value, bytes):
        raise EncodeError(f"{data_type.name} needs bytes, got {value!r}")
    return value


def decode_value(data_type: DataType, data: bytes) -> Value:
    """Decode one object value; the length must be exactly the type's size."""
    size = data_type.size
    if size is not None:
        if len(data) != size:
            raise DecodeError(f"{data_type.name} needs {size} bytes, got {len(data)}")
        value = int.from_bytes(data, "little", signed=data_type.is_signed)
        if data_type is DataType.BOOLEAN and value > 1:
            raise DecodeError(f"BOOLEAN must be 0 or 1, got {value}")
        return value
    if data_type is DataType.VISIBLE_STRING:
        try:
            return bytes(data).decode("ascii")
        except UnicodeDecodeError as err:
            raise DecodeError("VISIBLE_STRING must be ASCII") from err
    return bytes(data)


# -- COB-IDs of the pre-defined connection set ----------------------------------------------


NMT_COB_ID = 0x000
"""COB-ID of NMT node control (broadcast, no node id)."""
SYNC_COB_ID = 0x080
"""Default COB-ID of the SYNC object (0x1005 holds the configured one)."""


class Function(IntEnum):
    """Function codes of the pre-defined connection set (COB-ID = base + node id)."""

    EMCY = 0x080
    TPDO1 = 0x180
    RPDO1 = 0x200
    TPDO2 = 0x280
    RPDO2 = 0x300
    TPDO3 = 0x380
    RPDO3 = 0x400
    TPDO4 = 0x480
    RPDO4 = 0x500
    SDO_TX = 0x580  # server -> client
    SDO_RX = 0x600  # client -> server
    HEARTBEAT = 0x700


def check_node_id(node_id: int) -> int:
    """Return ``node_id`` if it is a valid CANopen node id (1..127), else raise EncodeError."""
    if isinstance(node_id, bool) or not isinstance(node_id, int) or not 1 <= node_id <= 127:
        raise EncodeError(f"node id must be 1..127, got {node_id!r}")
    return node_id


def cob_id(function: Function, node_id: int) -> int:
    """The default 11-bit COB-ID of ``function`` for ``node_id``."""
    return int(function) + check_node_id(node_id)


# -- NMT, heartbeat, SYNC, EMCY ---------------------------------------------------------------


class NmtCommand(IntEnum):
    """NMT node-control command specifiers (byte 0 of COB-ID 0x000)."""

    START = 0x01
    STOP = 0x02
    ENTER_PRE_OPERATIONAL = 0x80
    RESET_NODE = 0x81
    RESET_COMMUNICATION = 0x82


class NmtState(IntEnum):
    """NMT states as a heartbeat message codes them (0x00 is the boot-up message)."""

    BOOT_UP = 0x00
    STOPPED = 0x04
    OPERATIONAL = 0x05
    PRE_OPERATIONAL = 0x7F


def encode_nmt(command: NmtCommand, node_id: int) -> bytes:
    """NMT node control: ``[command, node_id]``; node id 0 addresses all nodes."""
    if node_id != 0:
        check_node_id(node_id)
    return bytes((NmtCommand(command), node_id))


def decode_nmt(data: bytes) -> tuple[NmtCommand, int]:
    """Decode an NMT node-control frame into (command, addressed node id, 0 = all)."""
    if len(data) != 2:
        raise DecodeError(f"NMT frame needs 2 bytes, got {len(data)}")
    try:
        command = NmtCommand(data[0])
    except ValueError as err:
        raise DecodeError(f"unknown NMT command 0x{data[0]:02X}") from err
    if data[1] > 127:
        raise DecodeError(f"NMT node id must be 0..127, got {data[1]}")
    return command, data[1]


def encode_heartbeat(state: NmtState) -> bytes:
    """Heartbeat (or boot-up, state 0x00) data: one byte."""
    return bytes((NmtState(state),))


def decode_heartbeat(data: bytes) -> NmtState:
    """Decode a heartbeat; the node-guarding toggle bit 7 must be clear."""
    if len(data) != 1:
        raise DecodeError(f"heartbeat needs 1 byte, got {len(data)}")
    try:
        return NmtState(data[0])
    except ValueError as err:
        raise DecodeError(f"unknown NMT state 0x{data[0]:02X}") from err


def encode_sync(counter: int | None = None) -> bytes:
    """SYNC data: empty, or one counter byte 1..240."""
    if counter is None:
        return b""
    if isinstance(counter, bool) or not 1 <= counter <= 240:
        raise EncodeError(f"SYNC counter must be 1..240, got {counter!r}")
    return bytes((counter,))


def decode_sync(data: bytes) -> int | None:
    """Decode SYNC data: None without counter, else the counter (1..240)."""
    if len(data) == 0:
        return None
    if len(data) != 1:
        raise DecodeError(f"SYNC has 0 or 1 data bytes, got {len(data)}")
    if not 1 <= data[0] <= 240:
        raise DecodeError(f"SYNC counter must be 1..240, got {data[0]}")
    return data[0]


@dataclass(frozen=True)
class Emcy:
    """One emergency message: error code, error register 0x1001, 5 manufacturer bytes."""

    error_code: int
    error_register: int
    manufacturer: bytes = bytes(5)


def encode_emcy(emcy: Emcy) -> bytes:
    """EMCY data: error code (UNSIGNED16), error register (UNSIGNED8), 5 manufacturer bytes."""
    if not 0 <= emcy.error_code <= 0xFFFF:
        raise EncodeError(f"EMCY error code must be 0..0xFFFF, got {emcy.error_code}")
    if not 0 <= emcy.error_register <= 0xFF:
        raise EncodeError(f"error register must be 0..0xFF, got {emcy.error_register}")
    if len(emcy.manufacturer) > 5:
        raise EncodeError(f"EMCY has 5 manufacturer bytes, got {len(emcy.manufacturer)}")
    return struct.pack("<HB", emcy.error_code, emcy.error_register) + emcy.manufacturer.ljust(
        5, b"\x00"
    )


def decode_emcy(data: bytes) -> Emcy:
    """Decode an 8-byte EMCY message."""
    if len(data) != 8:
        raise DecodeError(f"EMCY needs 8 bytes, got {len(data)}")
    code, register = struct.unpack_from("<HB", data)
    return Emcy(code, register, bytes(data[3:8]))


# -- SDO --------------------------------------------------------------------------------------

SDO_FRAME_LENGTH = 8
_MUX = struct.Struct("<BHB")  # command byte, index, subindex


@dataclass(frozen=True)
class InitiateDownloadRequest:
    """Client -> server, ccs 1. Expedited: ``data`` holds the value (``size`` None when the
    client did not indicate it, then ``data`` is all 4 bytes). Segmented: ``data`` is empty
    and ``size`` is the indicated total or None."""

    index: int
    subindex: int
    expedited: bool
    size: int | None
    data: bytes = b""


@dataclass(frozen=True)
class DownloadSegmentRequest:
    """Client -> server, ccs 0: 0..7 data bytes, ``last`` when no more segments follow."""

    toggle: bool
    data: bytes
    last: bool


@dataclass(frozen=True)
class InitiateUploadRequest:
    """Client -> server, ccs 2."""

    index: int
    subindex: int


@dataclass(frozen=True)
class UploadSegmentRequest:
    """Client -> server, ccs 3."""

    toggle: bool


@dataclass(frozen=True)
class AbortTransfer:
    """Either direction, cs 4: the transfer of ``index:subindex`` ends with ``code``."""

    index: int
    subindex: int
    code: int


@dataclass(frozen=True)
class InitiateDownloadResponse:
    """Server -> client, scs 3."""

    index: int
    subindex: int


@dataclass(frozen=True)
class DownloadSegmentResponse:
    """Server -> client, scs 1."""

    toggle: bool


@dataclass(frozen=True)
class InitiateUploadResponse:
    """Server -> client, scs 2. Expedited: ``data`` is the 1..4-byte value. Segmented: ``data``
    is empty and ``size`` the total number of bytes that the segments will carry."""

    index: int
    subindex: int
    expedited: bool
    size: int | None
    data: bytes = b""


@dataclass(frozen=True)
class UploadSegmentResponse:
    """Server -> client, scs 0: 0..7 data bytes, ``last`` on the final segment."""

    toggle: bool
    data: bytes
    last: bool


SdoRequest = (
    InitiateDownloadRequest
    | DownloadSegmentRequest
    | InitiateUploadRequest
    | UploadSegmentRequest
    | AbortTransfer
)
SdoResponse = (
    InitiateDownloadResponse
    | DownloadSegmentResponse
    | InitiateUploadResponse
    | UploadSegmentResponse
    | AbortTransfer
)


class SdoDecodeError(DecodeError):
    """A malformed SDO frame; ``index``/``subindex`` are what could be read (0 otherwise)."""

    def __init__(self, message: str, index: int = 0, subindex: int = 0) -> None:
        self.index = index
        self.subindex = subindex
        super().__init__(message)


def _check_mux(index: int, subindex: int) -> None:
    if not 0 <= index <= 0xFFFF:
        raise EncodeError(f"SDO index must be 0..0xFFFF, got {index}")
    if not 0 <= subindex <= 0xFF:
        raise EncodeError(f"SDO subindex must be 0..0xFF, got {subindex}")


def _mux_frame(command: int, index: int, subindex: int, payload: bytes = bytes(4)) -> bytes:
    _check_mux(index, subindex)
    return _MUX.pack(command, index, subindex) + payload.ljust(4, b"\x00")


def _segment_frame(command: int, toggle: bool, data: bytes, last: bool) -> bytes:
    if len(data) > 7:
        raise EncodeError(f"an SDO segment holds 0..7 bytes, got {len(data)}")
    byte0 = command | (0x10 if toggle else 0) | ((7 - len(data)) << 1) | (1 if last else 0)
    return bytes((byte0,)) + data.ljust(7, b"\x00")


def _expedited_or_segmented(
    command: int, index: int, subindex: int, expedited: bool, size: int | None, data: bytes
) -> bytes:
    if expedited:
        if size is None:
            if len(data) != 4:
                raise EncodeError("expedited transfer without size indication carries 4 bytes")
            return _mux_frame(command | 0x02, index, subindex, data)
        if not 1 <= size <= 4 or size != len(data):
            raise EncodeError(f"expedited transfer carries 1..4 bytes, got {len(data)}")
        return _mux_frame(command | ((4 - size) << 2) | 0x03, index, subindex, data)
    if data:
        raise EncodeError("a segmented initiate frame carries no data bytes")
    if size is None:
        return _mux_frame(command, index, subindex)
    if not 0 <= size <= 0xFFFF_FFFF:
        raise EncodeError(f"SDO size must fit UNSIGNED32, got {size}")
    return _mux_frame(command | 0x01, index, subindex, struct.pack("<I", size))


def encode_sdo_request(request: SdoRequest) -> bytes:
    """The 8 data bytes of an SDO request (client -> server, COB-ID 0x600 + node id)."""
    if isinstance(request, InitiateDownloadRequest):
        return _expedited_or_segmented(
            0x20, request.index, request.subindex, request.expedited, request.size, request.data
        )
    if isinstance(request, DownloadSegmentRequest):
        return _segment_frame(0x00, request.toggle, request.data, request.last)
    if isinstance(request, InitiateUploadRequest):
        return _mux_frame(0x40, request.index, request.subindex)
    if isinstance(request, UploadSegmentRequest):
        return bytes((0x60 | (0x10 if request.toggle else 0),)) + bytes(7)
    return _encode_abort(request)


def encode_sdo_response(response: SdoResponse) -> bytes:
    """The 8 data bytes of an SDO response (server -> client, COB-ID 0x580 + node id)."""
    if isinstance(response, InitiateDownloadResponse):
        return _mux_frame(0x60, response.index, response.subindex)
    if isinstance(response, DownloadSegmentResponse):
        return bytes((0x20 | (0x10 if response.toggle else 0),)) + bytes(7)
    if isinstance(response, InitiateUploadResponse):
        return _expedited_or_segmented(
            0x40,
            response.index,
            response.subindex,
            response.expedited,
            response.size,
            response.data,
        )
    if isinstance(response, UploadSegmentResponse):
        return _segment_frame(0x00, response.toggle, response.data, response.last)
    return _encode_abort(response)


def _encode_abort(abort: AbortTransfer) -> bytes:
    if not 0 <= abort.code <= 0xFFFF_FFFF:
        raise EncodeError(f"abort code must fit UNSIGNED32, got {abort.code}")
    return _mux_frame(0x80, abort.index, abort.subindex, struct.pack("<I", abort.code))


def _check_length(data: bytes) -> None:
    if len(data) != SDO_FRAME_LENGTH:
        index, subindex = (
            (int.from_bytes(data[1:3], "little"), data[3]) if len(data) >= 4 else (0, 0)
        )
        raise SdoDecodeError(f"SDO frame needs 8 bytes, got {len(data)}", index, subindex)


def _decode_initiate(data: bytes) -> tuple[int, int, bool, int | None, bytes]:
    """(index, subindex, expedited, size, data) of an initiate frame with bits ``n e s``."""
    command, index, subindex = _MUX.unpack_from(data)
    expedited = bool(command & 0x02)
    size_indicated = bool(command & 0x01)
    payload = bytes(data[4:8])
    if expedited:
        if size_indicated:
            size = 4 - ((command >> 2) & 0x03)
            return index, subindex, True, size, payload[:size]
        return index, subindex, True, None, payload
    if command & 0x0C:
        raise SdoDecodeError("n must be 0 in a segmented initiate frame", index, subindex)
    if size_indicated:
        return index, subindex, False, struct.unpack("<I", payload)[0], b""
    return index, subindex, False, None, b""


def _decode_segment(data: bytes) -> tuple[bool, bytes, bool]:
    command = data[0]
    length = 7 - ((command >> 1) & 0x07)
    return bool(command & 0x10), bytes(data[1 : 1 + length]), bool(command & 0x01)


def decode_sdo_request(data: bytes) -> SdoRequest:
    """Decode an SDO request frame; raise SdoDecodeError when it is malformed.

    Block transfers (ccs 5, 6) and the reserved ccs 7 are rejected as unknown commands.
    """
    _check_length(data)
    ccs = data[0] >> 5
    if ccs == 1:
        return InitiateDownloadRequest(*_decode_initiate(data))
    if ccs == 0:
        return DownloadSegmentRequest(*_decode_segment(data))
    if ccs == 2:
        _, index, subindex = _MUX.unpack_from(data)
        return InitiateUploadRequest(index, subindex)
    if ccs == 3:
        return UploadSegmentRequest(bool(data[0] & 0x10))
    if ccs == 4:
        _, index, subindex = _MUX.unpack_from(data)
        return AbortTransfer(index, subindex, struct.unpack_from("<I", data, 4)[0])
    _, index, subindex = _MUX.unpack_from(data)
    raise SdoDecodeError(f"unsupported SDO command specifier {ccs}", index, subindex)


def decode_sdo_response(data: bytes) -> SdoResponse:
    """Decode an SDO response frame; raise SdoDecodeError when it is malformed."""
    _check_length(data)
    scs = data[0] >> 5
    if scs == 3:
        _, index, subindex = _MUX.unpack_from(data)
        return InitiateDownloadResponse(index, subindex)
    if scs == 1:
        return DownloadSegmentResponse(bool(data[0] & 0x10))
    if scs == 2:
        return InitiateUploadResponse(*_decode_initiate(data))
    if scs == 0:
        return UploadSegmentResponse(*_decode_segment(data))
    if scs == 4:
        _, index, subindex = _MUX.unpack_from(data)
        return AbortTransfer(index, subindex, struct.unpack_from("<I", data, 4)[0])
    _, index, subindex = _MUX.unpack_from(data)
    raise SdoDecodeError(f"unsupported SDO command specifier {scs}", index, subindex)


# -- PDO --------------------------------------------------------------------------------------


DUMMY_INDICES = range(0x0001, 0x0008)
"""CiA 301: the static data types BOOLEAN 0x0001 ... UNSIGNED32 0x0007 may be mapped (sub-index
0, the type's length) as dummy entries: bytes of a PDO that the receiver ignores, where the EDS's
[DummyUsage] allows them (``DummyNNNN=1``)."""


def is_dummy_index(index: int) -> bool:
    """True if a mapping entry of ``index`` is a dummy (a static data type 0x0001-0x0007)."""
    return index in DUMMY_INDICES


@dataclass(frozen=True)
class MappedObject:
    """One PDO mapping entry: the object, its bit length (a whole number of bytes) and type;
    a dummy entry (:func:`dummy_object`) carries no value, its bytes are zeros when sent and
    skipped when received."""

    index: int
    subindex: int
    bit_length: int
    data_type: DataType

    @property
    def entry(self) -> int:
        """The UNSIGNED32 mapping-entry value: index << 16 | subindex << 8 | bit length."""
        return (self.index << 16) | (self.subindex << 8) | self.bit_length

    @property
    def is_dummy(self) -> bool:
        """True for a dummy entry (a static data type's index): bytes that carry no value."""
        return is_dummy_index(self.index)


PdoMapping = tuple[MappedObject, ...]


def dummy_object(index: int, bit_length: int) -> MappedObject | None:
    """The dummy entry ``index`` (a static data type 0x0002-0x0007) of ``bit_length`` as a
    mapped object, None if it is none the bench can map: another index, a length other than
    its data type's, or BOOLEAN 0x0001 (1 bit: no whole byte)."""
    if not is_dummy_index(index) or index == DataType.BOOLEAN:
        return None
    data_type = DataType(index)
    if data_type.bits != bit_length:
        return None
    return MappedObject(index, 0, bit_length, data_type)


def mapping_length(mapping: PdoMapping) -> int:
    """Data length [bytes] of a PDO with this mapping (its dummy entries included)."""
    return sum(obj.bit_length for obj in mapping) // 8


def carried(mapping: PdoMapping) -> PdoMapping:
    """The entries of ``mapping`` that carry a value (all but the dummies), in order: what
    :func:`pack_pdo` takes and :func:`unpack_pdo` gives one value for."""
    return tuple(obj for obj in mapping if not obj.is_dummy)


def pack_pdo(mapping: PdoMapping, values: Sequence[Value]) -> bytes:
    """PDO data for ``values``, one per object that carries a value (:func:`carried`), in
    mapping order (each must suit its object's data type: EncodeError otherwise); zeros in the
    dummy entries."""
    objects = carried(mapping)
    if len(values) != len(objects):
        raise EncodeError(f"mapping has {len(objects)} objects, got {len(values)} values")
    given = iter(values)
    data = b"".join(
        bytes(obj.bit_length // 8) if obj.is_dummy else encode_value(obj.data_type, next(given))
        for obj in mapping
    )
    if len(data) > 8:
        raise EncodeError(f"PDO data is {len(data)} bytes, more than 8")
    return data


def unpack_pdo(mapping: PdoMapping, data: bytes) -> tuple[int, ...]:
    """Integer values of the mapped objects that carry one (dummy entries skipped); the data
    length must match the mapping exactly."""
    expected = mapping_length(mapping)
    if len(data) != expected:
        raise DecodeError(f"PDO needs {expected} bytes, got {len(data)}")
    values: list[int] = []
    offset = 0
    for obj in mapping:
        size = obj.bit_length // 8
        if not obj.is_dummy:
            value = decode_value(obj.data_type, data[offset : offset + size])
            assert isinstance(value, int)
            values.append(value)
        offset += size
    return tuple(values)


_STRUCT_CODES = {
    (1, False): "B", (1, True): "b", (2, False): "H", (2, True): "h",
    (4, False): "I", (4, True): "i", (8, False): "Q", (8, True): "q",
}  # fmt: skip


def pdo_struct(mapping: PdoMapping) -> struct.Struct:
    """A little-endian struct for a mapping of 1, 2, 4 or 8-byte integers (a fast path of
    :func:`pack_pdo` and :func:`unpack_pdo` for fixed mappings: a dummy entry is pad bytes,
    zeros when packed, no value when unpacked); EncodeError for other sizes."""
    codes = []
    for obj in mapping:
        if obj.is_dummy:
            codes.append(f"{obj.bit_length // 8}x")
            continue
        code = _STRUCT_CODES.get((obj.bit_length // 8, obj.data_type.is_signed))
        if code is None or not obj.data_type.is_integral or obj.data_type is DataType.BOOLEAN:
            raise EncodeError(f"0x{obj.index:04X}:{obj.subindex:02X} has no fixed struct layout")
        codes.append(code)
    return struct.Struct("<" + "".join(codes))
