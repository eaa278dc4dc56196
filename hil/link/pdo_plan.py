"""Which objects the cyclic PDOs carry, and what that costs on the bus.

``STANDARD``: RPDO1 controlword + target torque (4 bytes); TPDO1 statusword + position actual
(6 bytes); TPDO2 velocity actual + torque actual + error code (8 bytes): 332-400 bits a cycle
with SYNC, so one axis fits 2500 Hz at 1 Mbit/s.
``COMPACT``: RPDO1 target torque (2 bytes); TPDO1 position actual + velocity actual (8 bytes);
the controlword goes by SDO and the statusword by event-driven TPDO2 (on change only), so two
axes fit 2000 Hz at 1 Mbit/s. Torque actual is not carried (the feedback reports NaN).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from hil.bus.load import BusLoad, FrameSpec, check_bus_load, cycle_load
from protocols.codec import MappedObject, PdoMapping, mapping_length
from protocols.datatypes import DataType
from protocols.od import Index

SYNCHRONOUS = 1  # transmission type: every SYNC
ON_CHANGE = 255  # transmission type: event-driven (device profile specific)


def _obj(index: int, data_type: DataType, subindex: int = 0) -> MappedObject:
    bits = data_type.bits
    assert bits is not None
    return MappedObject(index, subindex, bits, data_type)


CONTROLWORD = _obj(Index.CONTROLWORD, DataType.UNSIGNED16)
TARGET_TORQUE = _obj(Index.TARGET_TORQUE, DataType.INTEGER16)
STATUSWORD = _obj(Index.STATUSWORD, DataType.UNSIGNED16)
POSITION_ACTUAL = _obj(Index.POSITION_ACTUAL_VALUE, DataType.INTEGER32)
VELOCITY_ACTUAL = _obj(Index.VELOCITY_ACTUAL_VALUE, DataType.INTEGER32)
TORQUE_ACTUAL = _obj(Index.TORQUE_ACTUAL_VALUE, DataType.INTEGER16)
ERROR_CODE = _obj(Index.ERROR_CODE, DataType.UNSIGNED16)


@dataclass(frozen=True)
class PdoSpec:
    """One PDO: its number (1-4), mapping and transmission type."""

    number: int
    mapping: PdoMapping
    transmission_type: int

    @property
    def length(self) -> int:
        return mapping_length(self.mapping)


@dataclass(frozen=True)
class PdoPlan:
    """The cyclic PDOs of one drive. ``cyclic`` lists the frames sent every cycle."""

    name: str
    rpdos: tuple[PdoSpec, ...]
    tpdos: tuple[PdoSpec, ...]

    def cyclic_frames(self) -> list[FrameSpec]:
        """The frames one drive puts on the bus every cycle (SYNC not included)."""
        return [
            FrameSpec(p.length, name=f"{kind}{p.number}")
            for kind, pdos in (("RPDO", self.rpdos), ("TPDO", self.tpdos))
            for p in pdos
            if p.transmission_type == SYNCHRONOUS
        ]

    def carries(self, obj: MappedObject) -> bool:
        return any(obj in p.mapping for p in (*self.rpdos, *self.tpdos))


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


def cycle_frames(plans: Sequence[PdoPlan]) -> list[FrameSpec]:
    """Every frame of one cycle on a bus shared by drives with these plans, SYNC first."""
    return [FrameSpec(0, name="SYNC")] + [f for plan in plans for f in plan.cyclic_frames()]


def check_plans(
    plans: Sequence[PdoPlan], cycle_rate: float, bitrate: int, *, source: str = "bus"
) -> BusLoad:
    """The bus load of a cycle of these plans; warns above 80 %, refuses above 100 % with a
    message saying what would fit (:func:`hil.bus.load.check_bus_load`)."""
    load = cycle_load(cycle_frames(plans), cycle_rate, bitrate)
    check_bus_load(load, source=source)
    return load
