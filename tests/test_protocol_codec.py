"""The pure CANopen codec: golden bytes both ways, strict range checks."""

from __future__ import annotations

import pytest

from protocols import codec
from protocols.codec import (
    AbortTransfer,
    DownloadSegmentRequest,
    DownloadSegmentResponse,
    Emcy,
    Function,
    InitiateDownloadRequest,
    InitiateDownloadResponse,
    InitiateUploadRequest,
    InitiateUploadResponse,
    MappedObject,
    NmtCommand,
    NmtState,
    SdoDecodeError,
    UploadSegmentRequest,
    UploadSegmentResponse,
)
from protocols.datatypes import DataType
from protocols.errors import BenchError, DecodeError, EncodeError

# -- values ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("data_type", "value", "raw"),
    [
        (DataType.BOOLEAN, 1, "01"),
        (DataType.INTEGER8, -1, "ff"),
        (DataType.INTEGER16, -1000, "18 fc"),
        (DataType.INTEGER32, -(2**31), "00 00 00 80"),
        (DataType.UNSIGNED8, 255, "ff"),
        (DataType.UNSIGNED16, 0x6041, "41 60"),
        (DataType.UNSIGNED32, 0x00020192, "92 01 02 00"),
        (DataType.UNSIGNED24, 0x123456, "56 34 12"),
        (DataType.INTEGER64, -2, "fe ff ff ff ff ff ff ff"),
        (DataType.VISIBLE_STRING, "CiA", "43 69 41"),
        (DataType.OCTET_STRING, b"\x01\x02", "01 02"),
    ],
)
def test_value_round_trip(data_type: DataType, value: int | str | bytes, raw: str) -> None:
    assert codec.encode_value(data_type, value).hex(" ") == raw
    assert codec.decode_value(data_type, bytes.fromhex(raw)) == value


@pytest.mark.parametrize(
    ("data_type", "value"),
    [
        (DataType.UNSIGNED8, 256),
        (DataType.UNSIGNED16, -1),
        (DataType.INTEGER16, 32768),
        (DataType.INTEGER16, -32769),
        (DataType.INTEGER32, 2**31),
        (DataType.BOOLEAN, 2),
        (DataType.UNSIGNED8, True),  # bool is not an integer value here
        (DataType.UNSIGNED8, 1.0),
        (DataType.VISIBLE_STRING, b"bytes"),
        (DataType.VISIBLE_STRING, "\u00b5"),  # not ASCII
        (DataType.OCTET_STRING, "text"),
    ],
)
def test_value_out_of_range_raises_instead_of_wrapping(data_type: DataType, value: object) -> None:
    with pytest.raises(EncodeError):
        codec.encode_value(data_type, value)  # type: ignore[arg-type]


def test_errors_share_the_bench_root_and_builtins() -> None:
    with pytest.raises(BenchError):
        codec.encode_value(DataType.UNSIGNED8, 300)
    with pytest.raises(ValueError):
        codec.decode_value(DataType.UNSIGNED16, b"\x00")


@pytest.mark.parametrize(
    ("data_type", "raw"),
    [
        (DataType.UNSIGNED16, b"\x00"),
        (DataType.INTEGER32, b"\x00" * 5),
        (DataType.BOOLEAN, b"\x02"),
    ],
)
def test_decode_rejects_wrong_lengths(data_type: DataType, raw: bytes) -> None:
    with pytest.raises(DecodeError):
        codec.decode_value(data_type, raw)


# -- NMT, heartbeat, SYNC, EMCY, COB-IDs --------------------------------------------------------


def test_nmt() -> None:
    assert codec.encode_nmt(NmtCommand.START, 5) == b"\x01\x05"
    assert codec.encode_nmt(NmtCommand.RESET_COMMUNICATION, 0) == b"\x82\x00"
    assert codec.decode_nmt(b"\x80\x7f") == (NmtCommand.ENTER_PRE_OPERATIONAL, 127)
    for bad in (b"", b"\x01", b"\x01\x05\x00", b"\x03\x05", b"\x01\x80"):
        with pytest.raises(DecodeError):
            codec.decode_nmt(bad)
    with pytest.raises(EncodeError):
        codec.encode_nmt(NmtCommand.START, 128)


def test_heartbeat() -> None:
    assert codec.encode_heartbeat(NmtState.BOOT_UP) == b"\x00"
    assert codec.encode_heartbeat(NmtState.PRE_OPERATIONAL) == b"\x7f"
    assert codec.decode_heartbeat(b"\x05") is NmtState.OPERATIONAL
    for bad in (b"", b"\x05\x00", b"\x85", b"\x01"):
        with pytest.raises(DecodeError):
            codec.decode_heartbeat(bad)


def test_sync() -> None:
    assert codec.encode_sync() == b""
    assert codec.encode_sync(240) == b"\xf0"
    assert codec.decode_sync(b"") is None
    assert codec.decode_sync(b"\x01") == 1
    for bad_counter in (0, 241, True):
        with pytest.raises(EncodeError):
            codec.encode_sync(bad_counter)
    for bad in (b"\x00", b"\xf1", b"\x01\x02"):
        with pytest.raises(DecodeError):
            codec.decode_sync(bad)


def test_emcy() -> None:
    emcy = Emcy(0x8210, 0x11, b"\x05\x01\x03\x04\x00")
    raw = codec.encode_emcy(emcy)
    assert raw.hex(" ") == "10 82 11 05 01 03 04 00"
    assert codec.decode_emcy(raw) == emcy
    assert codec.encode_emcy(Emcy(0, 0)).hex(" ") == "00 00 00 00 00 00 00 00"
    with pytest.raises(EncodeError):
        codec.encode_emcy(Emcy(0x10000, 0))
    with pytest.raises(EncodeError):
        codec.encode_emcy(Emcy(0x1000, 0x100))
    with pytest.raises(EncodeError):
        codec.encode_emcy(Emcy(0x1000, 0, bytes(6)))
    with pytest.raises(DecodeError):
        codec.decode_emcy(bytes(7))


def test_cob_ids() -> None:
    assert codec.cob_id(Function.EMCY, 5) == 0x085
    assert codec.cob_id(Function.TPDO1, 5) == 0x185
    assert codec.cob_id(Function.RPDO4, 127) == 0x57F
    assert codec.cob_id(Function.SDO_RX, 1) == 0x601
    assert codec.cob_id(Function.HEARTBEAT, 5) == 0x705
    assert codec.SYNC_COB_ID == 0x080 and codec.NMT_COB_ID == 0x000
    for bad in (0, 128, -1):
        with pytest.raises(EncodeError):
            codec.cob_id(Function.TPDO1, bad)


# -- SDO ------------------------------------------------------------------------------------

REQUESTS = [
    (InitiateUploadRequest(0x1018, 1), "40 18 10 01 00 00 00 00"),
    (InitiateDownloadRequest(0x1017, 0, True, 2, b"\x64\x00"), "2b 17 10 00 64 00 00 00"),
    (InitiateDownloadRequest(0x6060, 0, True, 1, b"\x0a"), "2f 60 60 00 0a 00 00 00"),
    (InitiateDownloadRequest(0x1006, 0, True, 4, b"\xe8\x03\x00\x00"), "23 06 10 00 e8 03 00 00"),
    (
        InitiateDownloadRequest(0x1006, 0, True, None, b"\xe8\x03\x00\x00"),
        "22 06 10 00 e8 03 00 00",
    ),
    (InitiateDownloadRequest(0x607D, 1, False, 4), "21 7d 60 01 04 00 00 00"),
    (InitiateDownloadRequest(0x607D, 1, False, None), "20 7d 60 01 00 00 00 00"),
    (DownloadSegmentRequest(False, b"\x18\xfc", False), "0a 18 fc 00 00 00 00 00"),
    (DownloadSegmentRequest(True, b"\xff\xff", True), "1b ff ff 00 00 00 00 00"),
    (DownloadSegmentRequest(False, bytes(range(7)), True), "01 00 01 02 03 04 05 06"),
    (UploadSegmentRequest(False), "60 00 00 00 00 00 00 00"),
    (UploadSegmentRequest(True), "70 00 00 00 00 00 00 00"),
    (AbortTransfer(0x1008, 0, 0x05040000), "80 08 10 00 00 00 04 05"),
]

RESPONSES = [
    (
        InitiateUploadResponse(0x1000, 0, True, 4, bytes.fromhex("92010200")),
        "43 00 10 00 92 01 02 00",
    ),
    (InitiateUploadResponse(0x6041, 0, True, 2, b"\x50\x02"), "4b 41 60 00 50 02 00 00"),
    (InitiateUploadResponse(0x6061, 0, True, 1, b"\x0a"), "4f 61 60 00 0a 00 00 00"),
    (InitiateUploadResponse(0x1008, 0, False, 41), "41 08 10 00 29 00 00 00"),
    (InitiateDownloadResponse(0x1017, 0), "60 17 10 00 00 00 00 00"),
    (DownloadSegmentResponse(True), "30 00 00 00 00 00 00 00"),
    (UploadSegmentResponse(False, b"Frictio", False), "00 46 72 69 63 74 69 6f"),
    (UploadSegmentResponse(True, b" drive", True), "13 20 64 72 69 76 65 00"),
    (AbortTransfer(0x1234, 0, 0x06020000), "80 34 12 00 00 00 02 06"),
]


@pytest.mark.parametrize(("request_frame", "raw"), REQUESTS)
def test_sdo_request_golden(request_frame: codec.SdoRequest, raw: str) -> None:
    assert codec.encode_sdo_request(request_frame).hex(" ") == raw
    assert codec.decode_sdo_request(bytes.fromhex(raw)) == request_frame


@pytest.mark.parametrize(("response", "raw"), RESPONSES)
def test_sdo_response_golden(response: codec.SdoResponse, raw: str) -> None:
    assert codec.encode_sdo_response(response).hex(" ") == raw
    assert codec.decode_sdo_response(bytes.fromhex(raw)) == response


@pytest.mark.parametrize(
    "bad",
    [
        InitiateDownloadRequest(0x1017, 0, True, 5, bytes(5)),
        InitiateDownloadRequest(0x1017, 0, True, 2, b"\x00"),
        InitiateDownloadRequest(0x1017, 0, True, None, b"\x00"),
        InitiateDownloadRequest(0x1017, 0, False, 2, b"\x00\x00"),
        InitiateDownloadRequest(0x10000, 0, True, 1, b"\x00"),
        InitiateDownloadRequest(0x1017, 256, True, 1, b"\x00"),
        InitiateDownloadRequest(0x1017, 0, False, 2**32),
        DownloadSegmentRequest(False, bytes(8), True),
        AbortTransfer(0x1000, 0, 2**32),
    ],
)
def test_sdo_encode_is_strict(bad: codec.SdoRequest) -> None:
    with pytest.raises(EncodeError):
        codec.encode_sdo_request(bad)


def test_sdo_decode_errors_keep_the_multiplexer() -> None:
    with pytest.raises(SdoDecodeError) as info:
        codec.decode_sdo_request(bytes.fromhex("c0 08 10 00 00 00 00 00"))
    assert (info.value.index, info.value.subindex) == (0x1008, 0)
    with pytest.raises(SdoDecodeError) as info:
        codec.decode_sdo_request(bytes.fromhex("40 18 10 02 00"))
    assert (info.value.index, info.value.subindex) == (0x1018, 2)
    with pytest.raises(SdoDecodeError):
        codec.decode_sdo_request(bytes.fromhex("2c 17 10 00 00 00 00 00"))  # n with e = 0
    with pytest.raises(SdoDecodeError):
        codec.decode_sdo_response(b"")


# -- PDO ------------------------------------------------------------------------------------

STATUS_POSITION = (
    MappedObject(0x6041, 0, 16, DataType.UNSIGNED16),
    MappedObject(0x6064, 0, 32, DataType.INTEGER32),
)


def test_pdo_pack_unpack() -> None:
    assert codec.mapping_length(STATUS_POSITION) == 6
    raw = codec.pack_pdo(STATUS_POSITION, [0x1237, -2])
    assert raw.hex(" ") == "37 12 fe ff ff ff"
    assert codec.unpack_pdo(STATUS_POSITION, raw) == (0x1237, -2)
    assert STATUS_POSITION[1].entry == 0x60640020


def test_pdo_is_strict() -> None:
    with pytest.raises(EncodeError):
        codec.pack_pdo(STATUS_POSITION, [0x10000, 0])
    with pytest.raises(EncodeError):
        codec.pack_pdo(STATUS_POSITION, [0])
    too_long = (*STATUS_POSITION, MappedObject(0x6064, 0, 32, DataType.INTEGER32))
    with pytest.raises(EncodeError):
        codec.pack_pdo(too_long, [0, 0, 0])
    with pytest.raises(DecodeError):
        codec.unpack_pdo(STATUS_POSITION, bytes(5))
    with pytest.raises(DecodeError):
        codec.unpack_pdo(STATUS_POSITION, bytes(7))


def test_a_dummy_entry_is_zeros_when_packed_and_skipped_when_unpacked() -> None:
    """CiA 301 dummy mapping: 0x00060010 (UNSIGNED16, 16 bits) between the statusword and the
    position takes two bytes that carry no value; the struct fast path agrees byte for byte."""
    dummy = codec.dummy_object(0x0006, 16)
    assert dummy is not None and dummy.is_dummy and dummy.entry == 0x00060010
    padded = (STATUS_POSITION[0], dummy, STATUS_POSITION[1])
    assert codec.mapping_length(padded) == 8 and codec.carried(padded) == STATUS_POSITION
    raw = codec.pack_pdo(padded, [0x1237, -2])
    assert raw.hex(" ") == "37 12 00 00 fe ff ff ff"
    assert codec.unpack_pdo(padded, bytes.fromhex("37 12 ab cd fe ff ff ff")) == (0x1237, -2)
    layout = codec.pdo_struct(padded)
    assert layout.size == 8 and layout.pack(0x1237, -2) == raw
    assert layout.unpack(bytes.fromhex("37 12 ab cd fe ff ff ff")) == (0x1237, -2)
    with pytest.raises(EncodeError):
        codec.pack_pdo(padded, [0x1237, 0, -2])  # no value for the dummy
    # a length other than the data type's, BOOLEAN's single bit, an object index: no dummy
    assert codec.dummy_object(0x0006, 8) is None
    assert codec.dummy_object(0x0001, 1) is None
    assert codec.dummy_object(0x6040, 16) is None
    assert codec.dummy_object(0x0005, 8) == MappedObject(0x0005, 0, 8, DataType.UNSIGNED8)
