"""The link takes every data type from the drive's object dictionary (the shipped EDS unless it
is given another): SDO values, PDO mappings and their lengths; an object the dictionary lacks
is refused before anything goes on the bus."""

from __future__ import annotations

import dataclasses
import uuid
from collections.abc import Iterator
from pathlib import Path
from types import MappingProxyType

import can
import pytest

from hil.link.cia402 import CiA402Link
from hil.link.pdo_plan import COMPACT, STANDARD, TARGET_TORQUE, mapped_object
from hil.link.port import FramePort
from hil.link.sdo_client import SdoClient
from kernel.errors import ConfigError, LinkError, LinkTimeoutError
from protocols.datatypes import DataType
from protocols.od import Index, ObjectDictionary, eds_text, load
from tests.bench_support import drive_thread

NODE_ID = 1
NO_ANSWER = 0.05  # [s] SDO timeout where nothing answers: only the request matters


def _without(dictionary: ObjectDictionary, index: int) -> ObjectDictionary:
    entries = {key: e for key, e in dictionary.entries.items() if key[0] != index}
    return ObjectDictionary(dictionary.node_id, MappingProxyType(entries))


def _retyped(dictionary: ObjectDictionary, index: int, data_type: DataType) -> ObjectDictionary:
    entries = dict(dictionary.entries)
    entries[(index, 0)] = dataclasses.replace(entries[(index, 0)], data_type=data_type)
    return ObjectDictionary(dictionary.node_id, MappingProxyType(entries))


@pytest.fixture
def tapped() -> Iterator[tuple[FramePort, list[bytes]]]:
    """A port on a virtual bus nobody else is on, and the data of every frame it sends."""
    sent: list[bytes] = []
    channel = f"dictionary-{uuid.uuid4().hex[:8]}"
    with can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus:
        yield (
            FramePort(bus, tap=lambda msg, own: sent.append(bytes(msg.data)) if own else None),
            sent,
        )


def test_the_client_refuses_an_object_the_dictionary_lacks_before_sending(
    tapped: tuple[FramePort, list[bytes]],
) -> None:
    port, sent = tapped
    sdo = SdoClient(port, NODE_ID, dictionary=_without(load(NODE_ID), Index.SYNC_LOSS_LIMIT))
    with pytest.raises(LinkError, match=r"node 1: 0x2000:00 is not in the object dictionary"):
        sdo.write(Index.SYNC_LOSS_LIMIT, 0, 100)
    with pytest.raises(LinkError, match=r"0x6092:03 is not in the object dictionary"):
        sdo.read(Index.FEED_CONSTANT, 3)
    assert sent == []


def test_the_dictionary_decides_the_encoding(tapped: tuple[FramePort, list[bytes]]) -> None:
    """The same call sends 2 bytes (0x2B) with the shipped EDS's UNSIGNED16 and 4 bytes (0x23)
    for a drive whose EDS says UNSIGNED32."""
    port, sent = tapped
    for dictionary in (load(NODE_ID), _retyped(load(NODE_ID), 0x2000, DataType.UNSIGNED32)):
        sdo = SdoClient(port, NODE_ID, dictionary=dictionary, timeout=NO_ANSWER)
        with pytest.raises(LinkTimeoutError):
            sdo.write(Index.SYNC_LOSS_LIMIT, 0, 100)
    # each request, then the client's abort 0x05040000 (SDO protocol timed out)
    assert [d.hex(" ") for d in sent] == [
        "2b 00 20 00 64 00 00 00",
        "80 00 20 00 00 00 04 05",
        "23 00 20 00 64 00 00 00",
        "80 00 20 00 00 00 04 05",
    ]


def test_pdo_mappings_take_length_and_type_from_the_dictionary() -> None:
    shipped = load(NODE_ID)
    assert mapped_object(shipped, TARGET_TORQUE).entry == 0x60710010
    assert [o.entry for o in STANDARD.tpdos[1].mapping(shipped)] == [
        0x606C0020,
        0x60770010,
        0x603F0010,
    ]
    wide = _retyped(shipped, Index.TARGET_TORQUE, DataType.INTEGER32)
    assert mapped_object(wide, TARGET_TORQUE).entry == 0x60710020
    assert mapped_object(wide, TARGET_TORQUE).data_type is DataType.INTEGER32
    assert [f.dlc for f in COMPACT.cyclic_frames(shipped)] == [2, 8]
    assert [f.dlc for f in COMPACT.cyclic_frames(wide)] == [4, 8]


def test_a_plan_the_dictionary_cannot_map_is_refused_before_any_frame(
    tapped: tuple[FramePort, list[bytes]],
) -> None:
    port, sent = tapped
    lacking = _without(load(NODE_ID), Index.TORQUE_ACTUAL_VALUE)
    with pytest.raises(ConfigError, match=r"'0x6077:00': an object to map into a PDO"):
        CiA402Link(port, NODE_ID, plan=STANDARD, dictionary=lacking)
    CiA402Link(port, NODE_ID, plan=COMPACT, dictionary=lacking)  # does not map 0x6077
    unmappable = _without(load(NODE_ID), Index.TARGET_TORQUE)
    entries = dict(unmappable.entries)
    rated = entries[(Index.MOTOR_RATED_TORQUE, 0)]
    entries[(Index.TARGET_TORQUE, 0)] = dataclasses.replace(rated, index=Index.TARGET_TORQUE)
    not_mappable = ObjectDictionary(NODE_ID, MappingProxyType(entries))
    with pytest.raises(ConfigError, match=r"'0x6071:00': PDO-mappable"):
        CiA402Link(port, NODE_ID, plan=COMPACT, dictionary=not_mappable)
    with pytest.raises(ConfigError, match=r"node 2's"):
        CiA402Link(port, NODE_ID, dictionary=load(2))
    assert sent == []


def test_a_dictionary_without_feed_constant_takes_the_lead_given() -> None:
    """A drive whose EDS has no 0x6092: the link does not ask for it and uses ``lead``."""
    asked: list[int] = []

    def tap(msg: can.Message, own: bool) -> None:
        if own and msg.arbitration_id == 0x600 + NODE_ID and msg.data[0] == 0x40:
            asked.append(msg.data[1] | msg.data[2] << 8)

    lacking = _without(load(NODE_ID), Index.FEED_CONSTANT)
    with (
        drive_thread("hapticmaster-z", node_id=NODE_ID) as (channel, _),
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus,
    ):
        port = FramePort(bus, tap=tap)
        with pytest.raises(LinkError, match="no feed constant 0x6092; give the lead"):
            CiA402Link(port, NODE_ID, dictionary=lacking).connect()
        info = CiA402Link(port, NODE_ID, dictionary=lacking, lead=0.005).connect()
    assert info.lead == 0.005
    assert Index.FEED_CONSTANT not in asked
    assert Index.MANUFACTURER_DEVICE_NAME in asked


def test_a_drives_own_eds_is_read_and_what_the_bench_cannot_type_left_out(
    tmp_path: Path,
) -> None:
    """A real drive's EDS (here: the shipped one with a REAL32 manufacturer object and its
    feed constant in a type this bench does not know) loads; the link uses it."""
    text = eds_text().replace(
        "[2000]\nParameterName=SYNC loss limit\nObjectType=0x7\nDataType=0x0006",
        "[2000]\nParameterName=SYNC loss limit\nObjectType=0x7\nDataType=0x0008",
    )
    text = text.replace(
        "[6092sub1]\nParameterName=Feed [um]\nObjectType=0x7\nDataType=0x0007",
        "[6092sub1]\nParameterName=Feed [um]\nObjectType=0x7\nDataType=0x0008",
    )
    eds = tmp_path / "vendor.eds"
    eds.write_text(text, encoding="ascii")
    own = load(NODE_ID, eds)
    assert own.unsupported == ("0x2000:00", "0x6092:01")
    assert (Index.FEED_CONSTANT, 1) not in own and (Index.DEVICE_TYPE, 0) in own
    with (
        drive_thread("hapticmaster-z", node_id=NODE_ID) as (channel, _),
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus,
    ):
        info = CiA402Link(FramePort(bus), NODE_ID, dictionary=own, lead=0.0102).connect()
    assert info.lead == 0.0102 and info.counts_per_rev == 2000
    broken = (
        "[DeviceInfo]\nVendorName=x\n[MandatoryObjects]\nSupportedObjects=1\n1=0x1000\n"
        "[1000]\nDataType=nonsense\n"
    )
    (tmp_path / "broken.eds").write_text(broken, encoding="ascii")
    with pytest.raises(ConfigError, match=r"broken\.eds: '-': an EDS file canopen can read"):
        load(NODE_ID, tmp_path / "broken.eds")
