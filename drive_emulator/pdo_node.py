"""PDOs of the drive node: configuration from objects 0x1400-0x1BFF, its rules, and transfer.

* :func:`validate_pdo_write` holds the CiA 301 rules for writes to the PDO communication and
  mapping objects (SDO aborts 0x06090030, 0x06040041, 0x06040042, 0x08000022).
* :class:`PdoEngine` turns the current configuration into receive decoding and transmit
  scheduling: transmission types 0 (on SYNC if changed), 1-240 (every n-th SYNC) and 254/255
  (on change, and every event-timer period if 0x18xx:05 > 0) for TPDOs; 0-240 (buffered until
  the next SYNC) and 254/255 (applied on reception) for RPDOs. TPDOs answer a remote request
  only when bit 30 of their COB-ID is clear.

Mapping is byte-granular: each entry maps one whole object (its own bit length), or is a dummy
(CiA 301: a static data type 0x0002-0x0007, sub-index 0, its length) that the EDS's
[DummyUsage] allows: bytes an RPDO's decoding skips and a TPDO sends as zeros (CiA 301 defines
dummies for RPDOs; in a TPDO they are an extension some stacks share). A dummy the EDS does not
allow cannot be mapped (0x06040041).
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass, field
from enum import Enum

from drive_emulator.od_node import ObjectStore
from kernel.errors import ConfigError
from protocols.abort_codes import AbortCode
from protocols.codec import (
    MappedObject,
    PdoMapping,
    carried,
    dummy_object,
    is_dummy_index,
    mapping_length,
    pack_pdo,
    pdo_struct,
    unpack_pdo,
)
from protocols.datatypes import Value
from protocols.errors import EncodeError, SdoAbortError
from protocols.od import ObjectEntry

PDO_COUNT = 4
MAX_MAPPED_OBJECTS = 8
MAX_PDO_BITS = 64
COB_ID_NOT_VALID = 1 << 31
COB_ID_NO_RTR = 1 << 30
COB_ID_EXTENDED = 1 << 29
CAN_ID_MASK = 0x7FF
_RESERVED_COB_BITS = 0x1FFF_F800  # bits 11-28: must be 0 for an 11-bit CAN-ID

_RESTRICTED_CAN_IDS = (
    (0x000, 0x000),
    (0x001, 0x07F),
    (0x101, 0x180),
    (0x581, 0x5FF),
    (0x601, 0x67F),
    (0x6E0, 0x6FF),
    (0x701, 0x77F),
    (0x780, 0x7FF),
)


def is_restricted_can_id(can_id: int) -> bool:
    """True for the CAN-IDs CiA 301 (7.3.5) reserves and a PDO must not use."""
    return any(low <= can_id <= high for low, high in _RESTRICTED_CAN_IDS)


class Direction(Enum):
    """RPDO (received by the drive) or TPDO (sent by the drive)."""

    RECEIVE = "rpdo"
    TRANSMIT = "tpdo"

    @property
    def communication_base(self) -> int:
        """Index of PDO 1's communication parameter."""
        return 0x1400 if self is Direction.RECEIVE else 0x1800

    @property
    def mapping_base(self) -> int:
        """Index of PDO 1's mapping parameter."""
        return 0x1600 if self is Direction.RECEIVE else 0x1A00


def _layout(mapping: PdoMapping) -> str | None:
    """The struct format of a mapping of fixed-size integers, None for other mappings."""
    try:
        return pdo_struct(mapping).format
    except EncodeError:
        return None


@functools.lru_cache(maxsize=1024)
def pdo_of_index(index: int) -> tuple[Direction, int, bool] | None:
    """(direction, PDO number 1..4, is-mapping) for a PDO parameter index, else None."""
    for direction in Direction:
        for is_mapping, base in (
            (False, direction.communication_base),
            (True, direction.mapping_base),
        ):
            if base <= index < base + PDO_COUNT:
                return direction, index - base + 1, is_mapping
    return None


@dataclass(frozen=True)
class PdoConfig:
    """One PDO as its communication and mapping objects configure it.

    ``length`` [bytes], ``synchronous``, ``keys`` (the mapped (index, subindex) pairs that
    carry a value: no dummy) and ``layout`` (the mapping's ``struct`` format, dummies as pad
    bytes, None unless all are fixed-size integers) follow from the rest and are worked out
    once: they are the hot path of every cycle.
    """

    direction: Direction
    number: int
    cob_id: int  # 11-bit CAN-ID
    valid: bool
    rtr_allowed: bool
    transmission_type: int
    event_timer: int  # [ms], TPDO: event timer; RPDO: deadline monitoring (0 = off)
    mapping: PdoMapping
    length: int = field(init=False, compare=False)
    synchronous: bool = field(init=False, compare=False)
    """Types 0-240 act on SYNC; 254/255 are event-driven."""
    keys: tuple[tuple[int, int], ...] = field(init=False, compare=False, repr=False)
    layout: str | None = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        derived = {
            "length": mapping_length(self.mapping),
            "synchronous": self.transmission_type <= 240,
            "keys": tuple((obj.index, obj.subindex) for obj in carried(self.mapping)),
            "layout": _layout(self.mapping),
        }
        for name, value in derived.items():
            object.__setattr__(self, name, value)


def decode_entry(store: ObjectStore, value: int) -> MappedObject | None:
    """The mapped object a mapping entry value names (a dummy: if [DummyUsage] allows it), or
    None if it cannot be resolved."""
    index, subindex, bits = value >> 16, (value >> 8) & 0xFF, value & 0xFF
    if is_dummy_index(index):
        refused = store.od.dummy_refusal(index, subindex, bits)
        return None if refused else dummy_object(index, bits)
    if (index, subindex) not in store.od:
        return None
    entry = store.od.entry(index, subindex)
    if entry.data_type.bits != bits:
        return None
    return MappedObject(index, subindex, bits, entry.data_type)


def read_config(store: ObjectStore, direction: Direction, number: int) -> PdoConfig:
    """The configuration of PDO ``number`` as the store holds it now."""
    com = direction.communication_base + number - 1
    mapping_index = direction.mapping_base + number - 1
    raw_cob = store.get_int(com, 1)
    count = store.get_int(mapping_index, 0)
    mapped: list[MappedObject] = []
    for sub in range(1, count + 1):
        obj = decode_entry(store, store.get_int(mapping_index, sub))
        if obj is not None:
            mapped.append(obj)
    event_timer = store.get_int(com, 5) if (com, 5) in store.od else 0
    return PdoConfig(
        direction=direction,
        number=number,
        cob_id=raw_cob & CAN_ID_MASK,
        valid=not raw_cob & COB_ID_NOT_VALID,
        rtr_allowed=not raw_cob & COB_ID_NO_RTR,
        transmission_type=store.get_int(com, 2),
        event_timer=event_timer,
        mapping=tuple(mapped),
    )


# -- write rules ----------------------------------------------------------------------------


def check_cob_id_change(entry: ObjectEntry, old: int, new: int) -> None:
    """CiA 301 rules for a COB-ID object (PDO, EMCY): 11-bit only, no CAN-ID change while
    valid, no restricted CAN-ID when made valid. Aborts 0x06090030."""
    if new & (COB_ID_EXTENDED | _RESERVED_COB_BITS):
        raise SdoAbortError(AbortCode.INVALID_VALUE, entry.index, entry.subindex, "29-bit id")
    old_valid = not old & COB_ID_NOT_VALID
    new_valid = not new & COB_ID_NOT_VALID
    if old_valid and new_valid and (old & CAN_ID_MASK) != (new & CAN_ID_MASK):
        raise SdoAbortError(
            AbortCode.INVALID_VALUE, entry.index, entry.subindex, "CAN-ID changed while valid"
        )
    if new_valid and is_restricted_can_id(new & CAN_ID_MASK):
        raise SdoAbortError(
            AbortCode.INVALID_VALUE, entry.index, entry.subindex, "restricted CAN-ID"
        )


def validate_pdo_write(store: ObjectStore, entry: ObjectEntry, value: Value) -> None:
    """Refuse a write to a PDO parameter object that CiA 301 does not allow."""
    where = pdo_of_index(entry.index)
    if where is None or not isinstance(value, int):
        return
    direction, number, is_mapping = where
    com = direction.communication_base + number - 1
    valid = not store.get_int(com, 1) & COB_ID_NOT_VALID
    if not is_mapping:
        if entry.subindex == 1:
            check_cob_id_change(entry, store.get_int(com, 1), value)
        elif entry.subindex == 2 and not (value <= 240 or value >= 254):
            raise SdoAbortError(AbortCode.INVALID_VALUE, entry.index, 2, "transmission type")
        return
    if valid:
        raise SdoAbortError(
            AbortCode.CANNOT_TRANSFER_DEVICE_STATE, entry.index, entry.subindex, "PDO is valid"
        )
    if entry.subindex == 0:
        _check_mapping_count(store, direction, entry.index, value)
    else:
        if store.get_int(entry.index, 0) != 0:
            raise SdoAbortError(
                AbortCode.CANNOT_TRANSFER_DEVICE_STATE,
                entry.index,
                entry.subindex,
                "sub-index 0 must be 0 while the mapping is changed",
            )
        if value != 0:
            _check_mappable(store, direction, entry, value)


def _check_mappable(store: ObjectStore, direction: Direction, at: ObjectEntry, value: int) -> None:
    obj = decode_entry(store, value)
    if obj is None:
        raise SdoAbortError(AbortCode.OBJECT_CANNOT_BE_MAPPED, at.index, at.subindex)
    if obj.is_dummy:
        return  # mappable either way: nothing is read or written
    target = store.od.entry(obj.index, obj.subindex)
    usable = target.access.writable if direction is Direction.RECEIVE else target.access.readable
    if not (target.pdo_mappable and usable):
        raise SdoAbortError(AbortCode.OBJECT_CANNOT_BE_MAPPED, at.index, at.subindex)


def _check_mapping_count(store: ObjectStore, direction: Direction, index: int, count: int) -> None:
    bits = 0
    for sub in range(1, count + 1):
        at = store.od.entry(index, sub)
        value = store.get_int(index, sub)
        _check_mappable(store, direction, at, value)
        bits += value & 0xFF
    if bits > MAX_PDO_BITS:
        raise SdoAbortError(AbortCode.PDO_LENGTH_EXCEEDED, index, 0)


def check_eds_mappings(store: ObjectStore, source: str) -> None:
    """Refuse an EDS whose valid PDOs' default mappings hold an entry the drive cannot map (a
    dummy its [DummyUsage] does not allow, an object it lacks or not mappable that way, or one
    of another length): :func:`read_config` would leave it out and send a PDO shorter than the
    EDS says. (An SDO write is checked as it is made: :func:`validate_pdo_write`.)

    :raises ConfigError: naming ``source`` (the EDS) and the mapping entry.
    """
    for direction in Direction:
        for number in _numbers():
            com = direction.communication_base + number - 1
            if store.get_int(com, 1) & COB_ID_NOT_VALID:
                continue
            index = direction.mapping_base + number - 1
            for sub in range(1, store.get_int(index, 0) + 1):
                value = store.get_int(index, sub)
                try:
                    _check_mappable(store, direction, store.od.entry(index, sub), value)
                except SdoAbortError:
                    raise ConfigError(
                        source, f"0x{index:04X}:{sub:02X}",
                        f"a mapping entry this drive can map ({direction.value.upper()}{number}); "
                        f"it maps 0x{value:08X}",
                    ) from None  # fmt: skip


# -- runtime --------------------------------------------------------------------------------


@dataclass
class _TpdoState:
    sync_count: int = 0
    last_data: bytes | None = None
    last_sent: float | None = None  # [s]
    sampled: bytes = b""


class PdoEngine:
    """Receive decoding and transmit scheduling for the PDO configuration in ``store``."""

    def __init__(self, store: ObjectStore) -> None:
        self.store = store
        self.rpdos: tuple[PdoConfig, ...] = ()
        self.tpdos: tuple[PdoConfig, ...] = ()
        self._pending: dict[int, bytes] = {}  # PDO number -> data, synchronous RPDOs
        self._tx: dict[int, _TpdoState] = {}
        self.reload()

    def reload(self) -> None:
        """Re-read every PDO's configuration (after a write to 0x1400-0x1BFF or a reset)."""
        self.rpdos = tuple(read_config(self.store, Direction.RECEIVE, n) for n in _numbers())
        self.tpdos = tuple(read_config(self.store, Direction.TRANSMIT, n) for n in _numbers())
        self._pending = {n: d for n, d in self._pending.items() if self.rpdos[n - 1].valid}
        self._tx = {n: self._tx.get(n, _TpdoState()) for n in _numbers()}
        od = self.store.od
        self._rpdo_ids: dict[int, PdoConfig] = {}
        for config in self.rpdos:
            if config.valid:
                self._rpdo_ids.setdefault(config.cob_id, config)
        self._rpdo_entries = {
            c.number: tuple(od.entry(index, sub) for index, sub in c.keys) for c in self.rpdos
        }
        self._sync_tpdos = tuple(c for c in self.tpdos if c.valid and c.synchronous)
        self._event_tpdos = tuple(c for c in self.tpdos if c.valid and not c.synchronous)

    def restart(self) -> None:
        """Forget buffered RPDOs and transmit history (on entering or leaving OPERATIONAL)."""
        self._pending.clear()
        self._tx = {n: _TpdoState() for n in _numbers()}

    def rpdo_for(self, can_id: int) -> PdoConfig | None:
        """The valid RPDO listening on ``can_id``, if any (the lowest-numbered one)."""
        return self._rpdo_ids.get(can_id)

    def tpdo_for(self, can_id: int) -> PdoConfig | None:
        """The valid TPDO sent on ``can_id``, if any."""
        for config in self.tpdos:
            if config.valid and config.cob_id == can_id:
                return config
        return None

    def decode(self, config: PdoConfig, data: bytes) -> list[tuple[ObjectEntry, int]]:
        """The (object, value) pairs an RPDO carries; DecodeError on a length mismatch."""
        layout = config.layout
        if layout is not None and len(data) == config.length:
            values: tuple[int, ...] = struct.unpack(layout, data)
        else:
            values = unpack_pdo(config.mapping, data)  # checks the length, or decodes the rest
        return list(zip(self._rpdo_entries[config.number], values, strict=True))

    def buffer(self, config: PdoConfig, data: bytes) -> None:
        """Keep a synchronous RPDO's data until the next SYNC (the latest one wins)."""
        self._pending[config.number] = bytes(data)

    def take_pending(self) -> list[tuple[PdoConfig, bytes]]:
        """The buffered synchronous RPDOs, in PDO order, emptying the buffer."""
        pending = [(self.rpdos[n - 1], d) for n, d in sorted(self._pending.items())]
        self._pending.clear()
        return pending

    def sample(self, config: PdoConfig) -> bytes:
        """Current data of a TPDO (one struct pack for the usual integer mappings)."""
        values = self.store.get_many(config.keys)
        layout = config.layout
        if layout is not None:
            try:
                return struct.pack(layout, *values)
            except struct.error:
                pass  # out of range: pack_pdo raises the precise EncodeError
        return pack_pdo(config.mapping, values)

    def on_sync(self, now: float) -> list[tuple[int, bytes]]:
        """(COB-ID, data) of the synchronous TPDOs due at this SYNC."""
        out: list[tuple[int, bytes]] = []
        for config in self._sync_tpdos:
            state = self._tx[config.number]
            data = self.sample(config)
            state.sampled = data
            if config.transmission_type == 0:
                due = data != state.last_data
            else:
                state.sync_count += 1
                due = state.sync_count >= config.transmission_type
            if due:
                state.sync_count = 0
                self._sent(state, data, now)
                out.append((config.cob_id, data))
        return out

    def on_event(self, now: float) -> list[tuple[int, bytes]]:
        """(COB-ID, data) of the event-driven TPDOs whose data changed or whose timer ran out."""
        out: list[tuple[int, bytes]] = []
        for config in self._event_tpdos:
            state = self._tx[config.number]
            data = self.sample(config)
            timer_due = (
                config.event_timer > 0
                and state.last_sent is not None
                and now - state.last_sent >= config.event_timer / 1000.0
            )
            if data != state.last_data or timer_due:
                self._sent(state, data, now)
                out.append((config.cob_id, data))
        return out

    def remote(self, config: PdoConfig, now: float) -> bytes | None:
        """Data answering a remote request for TPDO ``config``, None if RTR is not allowed."""
        if not config.rtr_allowed:
            return None
        state = self._tx[config.number]
        data = state.sampled if config.synchronous and state.sampled else self.sample(config)
        self._sent(state, data, now)
        return data

    @staticmethod
    def _sent(state: _TpdoState, data: bytes, now: float) -> None:
        state.last_data = data
        state.last_sent = now


def _numbers() -> range:
    return range(1, PDO_COUNT + 1)
