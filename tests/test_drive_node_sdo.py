"""SDO server: golden byte traces of expedited and segmented transfers and of every abort."""

from __future__ import annotations

import random

import pytest
from test_drive_node_support import NODE_ID, Harness

TX = 0x580 + NODE_ID
DEVICE_NAME = b"Friction HIL emulated CiA 402 servo drive"


@pytest.fixture
def harness() -> Harness:
    return Harness()


def answer(data: str) -> list[tuple[int, str]]:
    return [(TX, data)]


def abort(index: int, subindex: int, code: int) -> list[tuple[int, str]]:
    raw = bytes((0x80, index & 0xFF, index >> 8, subindex)) + code.to_bytes(4, "little")
    return [(TX, raw.hex(" "))]


# -- expedited ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("request_bytes", "response"),
    [
        ((0x40, 0x00, 0x10, 0x00), "43 00 10 00 92 01 02 00"),  # device type 0x00020192
        ((0x40, 0x18, 0x10, 0x00), "4f 18 10 00 04 00 00 00"),  # identity: 4 entries
        ((0x40, 0x18, 0x10, 0x01), "43 18 10 01 00 00 00 00"),  # vendor id
        ((0x40, 0x18, 0x10, 0x02), "43 18 10 02 02 04 00 00"),  # product code 0x402
        ((0x40, 0x18, 0x10, 0x03), "43 18 10 03 00 00 01 00"),  # revision 1.0
        ((0x40, 0x18, 0x10, 0x04), "43 18 10 04 01 00 00 00"),  # serial 1
        ((0x40, 0x02, 0x65, 0x00), "43 02 65 00 00 02 00 00"),  # supported modes: CST (bit 9)
        ((0x40, 0x14, 0x10, 0x00), "43 14 10 00 85 00 00 00"),  # COB-ID EMCY 0x80 + 5
        ((0x40, 0x06, 0x10, 0x00), "43 06 10 00 e8 03 00 00"),  # cycle period 1000 us
        ((0x40, 0x00, 0x20, 0x00), "4b 00 20 00 64 00 00 00"),  # SYNC-loss limit 100 (UNSIGNED16)
        ((0x40, 0x61, 0x60, 0x00), "4f 61 60 00 00 00 00 00"),  # mode display 0
        ((0x40, 0x72, 0x60, 0x00), "4b 72 60 00 b8 0b 00 00"),  # max torque 3000 per mille
        ((0x40, 0x76, 0x60, 0x00), "43 76 60 00 d0 07 00 00"),  # rated torque 2000 mN m
        ((0x40, 0x8F, 0x60, 0x01), "43 8f 60 01 00 10 00 00"),  # 4096 counts/rev
        ((0x40, 0x7D, 0x60, 0x01), "43 7d 60 01 00 00 00 80"),  # min limit -2^31
        ((0x40, 0x00, 0x1A, 0x01), "43 00 1a 01 10 00 41 60"),  # TPDO1 entry 1: 0x6041, 16 bit
        ((0x40, 0x00, 0x18, 0x01), "43 00 18 01 85 01 00 40"),  # TPDO1 COB-ID, no RTR
    ],
)
def test_expedited_upload(harness: Harness, request_bytes: tuple[int, ...], response: str) -> None:
    assert harness.sdo(*request_bytes) == answer(response)


def test_expedited_download_with_and_without_size(harness: Harness) -> None:
    assert harness.sdo(0x2B, 0x17, 0x10, 0x00, 0x64, 0x00) == answer("60 17 10 00 00 00 00 00")
    assert harness.node.value(0x1017) == 100
    # e = 1, s = 0: four data bytes, the object's own size (2) counts
    assert harness.sdo(0x22, 0x17, 0x10, 0x00, 0xC8, 0x00, 0xAA, 0xBB) == answer(
        "60 17 10 00 00 00 00 00"
    )
    assert harness.node.value(0x1017) == 200
    assert harness.sdo(0x23, 0x7D, 0x60, 0x02, 0xE8, 0x03, 0x00, 0x00) == answer(
        "60 7d 60 02 00 00 00 00"
    )
    assert harness.node.value(0x607D, 2) == 1000
    assert harness.sdo(0x2B, 0x71, 0x60, 0x00, 0x18, 0xFC) == answer("60 71 60 00 00 00 00 00")
    assert harness.node.value(0x6071) == -1000


# -- segmented ------------------------------------------------------------------------------


def test_segmented_upload_of_the_device_name(harness: Harness) -> None:
    assert harness.sdo(0x40, 0x08, 0x10, 0x00) == answer("41 08 10 00 29 00 00 00")
    received = b""
    toggle = 0
    while True:
        response = harness.sdo(0x60 | toggle)
        assert len(response) == 1
        raw = bytes.fromhex(response[0][1])
        assert raw[0] & 0xE0 == 0x00 and raw[0] & 0x10 == toggle
        length = 7 - ((raw[0] >> 1) & 0x07)
        received += raw[1 : 1 + length]
        toggle ^= 0x10
        if raw[0] & 0x01:
            break
    assert received == DEVICE_NAME
    assert not harness.node._sdo.busy


def test_segmented_upload_golden_trace(harness: Harness) -> None:
    trace = harness.sdo(0x40, 0x08, 0x10, 0x00)
    for toggle in (0x00, 0x10, 0x00, 0x10, 0x00, 0x10):
        trace += harness.sdo(0x60 | toggle)
    assert trace == [
        (TX, "41 08 10 00 29 00 00 00"),
        (TX, "00 46 72 69 63 74 69 6f"),  # "Frictio"
        (TX, "10 6e 20 48 49 4c 20 65"),  # "n HIL e"
        (TX, "00 6d 75 6c 61 74 65 64"),  # "mulated"
        (TX, "10 20 43 69 41 20 34 30"),  # " CiA 40"
        (TX, "00 32 20 73 65 72 76 6f"),  # "2 servo"
        (TX, "13 20 64 72 69 76 65 00"),  # " drive", n = 1, last
    ]


def test_segmented_download_in_two_segments(harness: Harness) -> None:
    trace = harness.sdo(0x21, 0x7D, 0x60, 0x01, 0x04, 0x00, 0x00, 0x00)  # size 4
    trace += harness.sdo(0x0A, 0x18, 0xFC)  # t = 0, 2 bytes, more follow
    trace += harness.sdo(0x1B, 0xFF, 0xFF)  # t = 1, 2 bytes, last
    assert trace == [
        (TX, "60 7d 60 01 00 00 00 00"),
        (TX, "20 00 00 00 00 00 00 00"),
        (TX, "30 00 00 00 00 00 00 00"),
    ]
    assert harness.node.value(0x607D, 1) == -1000


def test_segmented_download_without_size_indication(harness: Harness) -> None:
    assert harness.sdo(0x20, 0x17, 0x10, 0x00) == answer("60 17 10 00 00 00 00 00")
    assert harness.sdo(0x0B, 0x2C, 0x01) == answer("20 00 00 00 00 00 00 00")
    assert harness.node.value(0x1017) == 300


# -- aborts ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("request_bytes", "index", "subindex", "code"),
    [
        ((0x40, 0x34, 0x12, 0x00), 0x1234, 0, 0x06020000),  # object does not exist
        ((0x40, 0x18, 0x10, 0x07), 0x1018, 7, 0x06090011),  # subindex does not exist
        ((0x40, 0x00, 0x18, 0x03), 0x1800, 3, 0x06090011),  # no inhibit time
        ((0x2B, 0x41, 0x60, 0x00, 0x00, 0x00), 0x6041, 0, 0x06010002),  # ro
        ((0x23, 0x00, 0x10, 0x00, 0, 0, 0, 0), 0x1000, 0, 0x06010002),  # const
        ((0x2F, 0x18, 0x10, 0x00, 0x04), 0x1018, 0, 0x06010002),  # const sub 0
        ((0x23, 0x17, 0x10, 0x00, 1, 0, 0, 0), 0x1017, 0, 0x06070012),  # 4 bytes to U16
        ((0x2F, 0x17, 0x10, 0x00, 1), 0x1017, 0, 0x06070013),  # 1 byte to U16
        ((0x2B, 0x5A, 0x60, 0x00, 0x09, 0x00), 0x605A, 0, 0x06090031),  # option 9 > 8
        ((0x23, 0x06, 0x10, 0x00, 0x0A, 0, 0, 0), 0x1006, 0, 0x06090032),  # 10 us < 100
        ((0x2F, 0x60, 0x60, 0x00, 0x08), 0x6060, 0, 0x06090030),  # CSP not supported
        ((0x23, 0x05, 0x10, 0x00, 0x80, 0, 0, 0x40), 0x1005, 0, 0x06090030),  # SYNC producer
        ((0x21, 0x41, 0x60, 0x00, 0x02, 0, 0, 0), 0x6041, 0, 0x06010002),  # segmented to ro
        ((0x21, 0x17, 0x10, 0x00, 0x04, 0, 0, 0), 0x1017, 0, 0x06070012),  # announced 4 > 2
        ((0xC0, 0x08, 0x10, 0x00), 0x1008, 0, 0x05040001),  # block download
        ((0xA0, 0x08, 0x10, 0x00), 0x1008, 0, 0x05040001),  # block upload
        ((0xE0, 0x08, 0x10, 0x00), 0x1008, 0, 0x05040001),  # reserved ccs 7
        ((0x00, 0x01, 0x02), 0, 0, 0x05040001),  # segment without transfer
        ((0x60,), 0, 0, 0x05040001),  # upload segment without transfer
    ],
)
def test_abort_codes(
    harness: Harness, request_bytes: tuple[int, ...], index: int, subindex: int, code: int
) -> None:
    assert harness.sdo(*request_bytes) == abort(index, subindex, code)


def test_position_limits_must_not_cross(harness: Harness) -> None:
    assert harness.sdo(0x23, 0x7D, 0x60, 0x02, 0x10, 0x27, 0x00, 0x00) == answer(
        "60 7d 60 02 00 00 00 00"
    )  # max 10000
    assert harness.sdo(0x23, 0x7D, 0x60, 0x01, 0x11, 0x27, 0x00, 0x00) == abort(
        0x607D, 1, 0x06090036
    )  # min 10001 > max
    harness.sdo(0x23, 0x7D, 0x60, 0x01, 0x10, 0x27, 0x00, 0x00)  # min = max is fine
    assert harness.sdo(0x23, 0x7D, 0x60, 0x02, 0x0F, 0x27, 0x00, 0x00) == abort(
        0x607D, 2, 0x06090036
    )


def test_value_not_changed_by_an_aborted_write(harness: Harness) -> None:
    harness.sdo(0x2B, 0x5A, 0x60, 0x00, 0x09, 0x00)
    assert harness.node.value(0x605A) == 2


def test_frame_of_wrong_length_is_aborted(harness: Harness) -> None:
    assert harness.send(0x605, [0x40, 0x00, 0x10, 0x00, 0x00]) == abort(0x1000, 0, 0x05040001)
    assert harness.send(0x605, [0x40, 0x00]) == abort(0, 0, 0x05040001)
    assert harness.send(0x605, []) == abort(0, 0, 0x05040001)


def test_upload_toggle_error_aborts(harness: Harness) -> None:
    harness.sdo(0x40, 0x08, 0x10, 0x00)
    assert harness.sdo(0x70) == abort(0x1008, 0, 0x05030000)
    assert not harness.node._sdo.busy


def test_download_toggle_error_aborts(harness: Harness) -> None:
    harness.sdo(0x21, 0x7D, 0x60, 0x01, 0x04, 0x00, 0x00, 0x00)
    harness.sdo(0x0A, 0x18, 0xFC)
    assert harness.sdo(0x0B, 0xFF, 0xFF) == abort(0x607D, 1, 0x05030000)  # t must be 1
    assert harness.node.value(0x607D, 1) == -(2**31)


def test_download_shorter_than_announced_aborts(harness: Harness) -> None:
    harness.sdo(0x21, 0x7D, 0x60, 0x01, 0x04, 0x00, 0x00, 0x00)
    assert harness.sdo(0x09, 0x18, 0xFC, 0xFF) == abort(0x607D, 1, 0x06070010)  # 3 bytes, last


def test_download_longer_than_announced_aborts(harness: Harness) -> None:
    harness.sdo(0x21, 0x7D, 0x60, 0x01, 0x04, 0x00, 0x00, 0x00)
    assert harness.sdo(0x00, 1, 2, 3, 4, 5, 6, 7) == abort(0x607D, 1, 0x06070010)


def test_client_abort_ends_the_transfer_silently(harness: Harness) -> None:
    harness.sdo(0x40, 0x08, 0x10, 0x00)
    assert harness.sdo(0x80, 0x08, 0x10, 0x00, 0x00, 0x00, 0x04, 0x05) == []
    assert harness.sdo(0x60) == abort(0, 0, 0x05040001)


def test_new_initiate_replaces_a_transfer_in_progress(harness: Harness) -> None:
    harness.sdo(0x40, 0x08, 0x10, 0x00)
    harness.sdo(0x60)
    assert harness.sdo(0x40, 0x00, 0x10, 0x00) == answer("43 00 10 00 92 01 02 00")
    assert harness.sdo(0x40, 0x08, 0x10, 0x00) == answer("41 08 10 00 29 00 00 00")
    assert harness.sdo(0x60)[0][1].startswith("00 46")  # starts again with toggle 0


def test_idle_segmented_transfer_times_out(harness: Harness) -> None:
    harness.sdo(0x40, 0x08, 0x10, 0x00)
    assert harness.tick(0.5) == []
    harness.sdo(0x60)  # activity restarts the timer
    assert harness.tick(0.9) == []
    assert harness.tick(0.2) == abort(0x1008, 0, 0x05040000)
    assert harness.sdo(0x70) == abort(0, 0, 0x05040001)


def test_sdo_silent_when_stopped(harness: Harness) -> None:
    harness.send(0x000, [0x02, NODE_ID])
    assert harness.sdo(0x40, 0x00, 0x10, 0x00) == []
    harness.send(0x000, [0x80, NODE_ID])
    assert harness.sdo(0x40, 0x00, 0x10, 0x00) == answer("43 00 10 00 92 01 02 00")


def test_requests_for_other_nodes_are_ignored(harness: Harness) -> None:
    assert harness.send(0x600 + NODE_ID + 1, [0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]) == []
    assert harness.send(0x580 + NODE_ID, [0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]) == []


def test_garbage_always_gets_one_canopen_answer(harness: Harness) -> None:
    rng = random.Random(402)
    for _ in range(3000):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        response = harness.send(0x605, data)
        if len(data) == 8 and data[0] >> 5 == 4:
            assert response == []  # a client abort is never answered
        else:
            assert len(response) == 1 and response[0][0] == TX
            assert len(bytes.fromhex(response[0][1])) == 8
    harness.sdo(0x80)  # end whatever transfer the garbage started
    assert harness.sdo(0x40, 0x00, 0x10, 0x00) == answer("43 00 10 00 92 01 02 00")
