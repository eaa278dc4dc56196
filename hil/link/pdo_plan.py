"""Which objects the cyclic PDOs carry, and what that costs on the bus.

``STANDARD``: RPDO1 controlword + target torque (4 bytes); TPDO1 statusword + position actual
(6 bytes); TPDO2 velocity actual + torque actual + error code (8 bytes): 332-400 bits a cycle
with SYNC, so one axis fits 2500 Hz at 1 Mbit/s.
``COMPACT``: RPDO1 target torque (2 bytes); TPDO1 position actual + velocity actual (8 bytes);
the controlword goes by SDO and the statusword by event-driven TPDO2 (on change only), so two
axes fit 2000 Hz at 1 Mbit/s. Torque actual is not carried (the feedback reports NaN).

A plan names the objects it maps by index and subindex only; their bit lengths and data types
come from the drive's object dictionary (:meth:`PdoSpec.mapping`), the shipped EDS unless the
link is given another.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from hil.bus.load import BusLoad, FrameSpec, check_bus_load, cycle_load
from kernel.errors import ConfigError
from protocols import codec, od
from protocols.codec import MappedObject, PdoMapping, mapping_length
from protocols.datatypes import DataType
from protocols.od import Index, ObjectDictionary

SYNCHRONOUS = 1  # transmission type: every SYNC
ON_CHANGE = 255  # transmission type: event-driven (device profile specific)
_SIZING_NODE_ID = 1
"""Node id of the shipped dictionary that sizes plans for the bus-load check (data types and
sizes do not depend on the node id)."""


@dataclass(frozen=True)
class PdoObject:
    """An object a PDO carries, by address; the dictionary gives its length and type."""

    index: int
    subindex: int = 0


CONTROLWORD = PdoObject(Index.CONTROLWORD)
TARGET_TORQUE = PdoObject(Index.TARGET_TORQUE)
STATUSWORD = PdoObject(Index.STATUSWORD)
POSITION_ACTUAL = PdoObject(Index.POSITION_ACTUAL_VALUE)
VELOCITY_ACTUAL = PdoObject(Index.VELOCITY_ACTUAL_VALUE)
TORQUE_ACTUAL = PdoObject(Index.TORQUE_ACTUAL_VALUE)
ERROR_CODE = PdoObject(Index.ERROR_CODE)


def mapped_object(dictionary: ObjectDictionary, obj: PdoObject) -> MappedObject:
    """``obj`` as a mapping entry: bit length and data type from its dictionary entry (of a
    dummy, a static data type's index: its data type's, if the EDS's [DummyUsage] allows it).

    ConfigError if the dictionary lacks it, or it is not PDO-mappable or of variable length."""
    where = f"0x{obj.index:04X}:{obj.subindex:02X}"
    source = f"node {dictionary.node_id} object dictionary"
    if codec.is_dummy_index(obj.index):
        length = DataType(obj.index).bits or 0
        refused = dictionary.dummy_refusal(obj.index, obj.subindex, length)
        dummy = codec.dummy_object(obj.index, length)
        if refused or dummy is None:
            raise ConfigError(source, where, refused)
        return dummy
    if (obj.index, obj.subindex) not in dictionary:
        raise ConfigError(source, where, "an object to map into a PDO; there is none")
    entry = dictionary.entry(obj.index, obj.subindex)
    bits = entry.data_type.bits
    if not entry.pdo_mappable or bits is None:
        raise ConfigError(source, where, f"PDO-mappable; {entry.name} is not")
    return MappedObject(obj.index, obj.subindex, bits, entry.data_type)


@dataclass(frozen=True)
class PdoSpec:
    """One PDO: its number (1-4), the objects it carries (in order) and transmission type."""

    number: int
    objects: tuple[PdoObject, ...]
    transmission_type: int

    def mapping(self, dictionary: ObjectDictionary) -> PdoMapping:
        """The mapping entries of ``objects``, typed by ``dictionary``."""
        return tuple(mapped_object(dictionary, obj) for obj in self.objects)

    def length(self, dictionary: ObjectDictionary) -> int:
        """Data length [bytes] with the objects as ``dictionary`` types them."""
        return mapping_length(self.mapping(dictionary))


@dataclass(frozen=True)
class PdoPlan:
    """The PDOs of one drive; :meth:`cyclic_frames` lists the frames sent every cycle."""

    name: str
    rpdos: tuple[PdoSpec, ...]
    tpdos: tuple[PdoSpec, ...]

    def cyclic_frames(self, dictionary: ObjectDictionary | None = None) -> list[FrameSpec]:
        """The frames one drive puts on the bus every cycle (SYNC not included), sized by
        ``dictionary`` (default: the shipped EDS)."""
        dictionary = od.load(_SIZING_NODE_ID) if dictionary is None else dictionary
        return [
            FrameSpec(p.length(dictionary), name=f"{kind}{p.number}")
            for kind, pdos in (("RPDO", self.rpdos), ("TPDO", self.tpdos))
            for p in pdos
            if p.transmission_type == SYNCHRONOUS
        ]

    def carries(self, obj: PdoObject) -> bool:
        """True if one of the plan's PDOs maps ``obj``."""
        return any(obj in p.objects for p in (*self.rpdos, *self.tpdos))

    def mappings(
        self, node_id: int, dictionary: ObjectDictionary | None = None
    ) -> dict[int, PdoMapping]:
        """COB-ID -> mapping of each of the plan's PDOs for drive ``node_id`` (the default
        COB-IDs of the pre-defined connection set), typed by ``dictionary`` (default: the
        shipped EDS for that node)."""
        dictionary = od.load(node_id) if dictionary is None else dictionary
        return {
            codec.cob_id(codec.Function[f"{kind}{p.number}"], node_id): p.mapping(dictionary)
            for kind, pdos in (("RPDO", self.rpdos), ("TPDO", self.tpdos))
            for p in pdos
        }


STANDARD = PdoPlan(
    "standard",
    rpdos=(PdoSpec(1, (CONTROLWORD, TARGET_TORQUE), SYNCHRONOUS),),
    tpdos=(
        PdoSpec(1, (STATUSWORD, POSITION_ACTUAL), SYNCHRONOUS),
        PdoSpec(2, (VELOCITY_ACTUAL, TORQUE_ACTUAL, ERROR_CODE), SYNCHRONOUS),
    ),
)

COMPACT = PdoPlan(
    "compact",
    rpdos=(PdoSpec(1, (TARGET_TORQUE,), SYNCHRONOUS),),
    tpdos=(
        PdoSpec(1, (POSITION_ACTUAL, VELOCITY_ACTUAL), SYNCHRONOUS),
        PdoSpec(2, (STATUSWORD,), ON_CHANGE),
    ),
)

PLANS = {plan.name: plan for plan in (STANDARD, COMPACT)}


def cycle_frames(
    plans: Sequence[PdoPlan], dictionary: ObjectDictionary | None = None
) -> list[FrameSpec]:
    """Every frame of one cycle on a bus shared by drives with these plans, SYNC first, sized
    by ``dictionary`` (default: the shipped EDS)."""
    frames = [f for plan in plans for f in plan.cyclic_frames(dictionary)]
    return [FrameSpec(0, name="SYNC"), *frames]


def check_plans(
    plans: Sequence[PdoPlan],
    cycle_rate: float,
    bitrate: int,
    *,
    source: str = "bus",
    dictionary: ObjectDictionary | None = None,
) -> BusLoad:
    """The bus load of a cycle of these plans; warns above 80 %, refuses above 100 % with a
    message saying what would fit (:func:`hil.bus.load.check_bus_load`)."""
    load = cycle_load(cycle_frames(plans, dictionary), cycle_rate, bitrate)
    check_bus_load(load, source=source)
    return load
