"""The drive node's object store: current values of every object of the shipped EDS.

It answers SDO uploads and downloads with the generic CiA 301 checks (existence, access,
length, EDS value limits) and hands object-specific rules and side effects to two hooks that
the node supplies. Every refusal is an :class:`~protocols.errors.SdoAbortError` with the right
abort code; nothing here raises anything else on bad input.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from protocols.abort_codes import AbortCode
from protocols.codec import decode_value, encode_value
from protocols.datatypes import Value
from protocols.errors import CodecError, SdoAbortError
from protocols.od import ObjectDictionary, ObjectEntry

Validator = Callable[[ObjectEntry, Value], None]
"""Object-specific check of a value about to be written; raises SdoAbortError to refuse."""
Effect = Callable[[ObjectEntry, Value], None]
"""Side effect of a value that was written (state machine, PDO configuration, ...)."""

MAX_VARIABLE_LENGTH = 256
"""Largest value [bytes] the store accepts for a variable-length (string/domain) object."""


def _no_check(entry: ObjectEntry, value: Value) -> None:
    """Default validator: accept."""


def _no_effect(entry: ObjectEntry, value: Value) -> None:
    """Default effect: none."""


class ObjectStore:
    """Values of one node's object dictionary, initialised from the EDS defaults."""

    def __init__(
        self, od: ObjectDictionary, *, validate: Validator = _no_check, effect: Effect = _no_effect
    ) -> None:
        self._od = od
        self._validate = validate
        self._effect = effect
        self._values: dict[tuple[int, int], Value] = {}
        self.changes = 0
        """Counts every put, write and reset: unchanged means no value changed."""
        # (low, high) of every integer object: the hot path of put() checks only the range
        self._int_ranges: dict[tuple[int, int], tuple[int, int]] = {
            key: entry.data_type.value_range
            for key, entry in od.entries.items()
            if entry.data_type.is_integral
        }
        self.reset()

    @property
    def od(self) -> ObjectDictionary:
        """The dictionary (metadata) behind the values."""
        return self._od

    def reset(self, low: int = 0x0000, high: int = 0xFFFF) -> None:
        """Reload the EDS default of every object with ``low <= index <= high``."""
        self.changes += 1
        for key, entry in self._od.entries.items():
            if low <= key[0] <= high:
                self._values[key] = entry.default

    # -- drive-side access (no SDO rules) -------------------------------------------------
    def get(self, index: int, subindex: int = 0) -> Value:
        """Current value; KeyError if the object does not exist."""
        return self._values[(index, subindex)]

    def get_int(self, index: int, subindex: int = 0) -> int:
        """Current value of an integer object."""
        value = self._values[(index, subindex)]
        if type(value) is not int and not isinstance(value, int):
            raise TypeError(f"0x{index:04X}:{subindex:02X} is not an integer object")
        return value

    def get_many(self, keys: Sequence[tuple[int, int]]) -> list[Value]:
        """Current values by (index, subindex) pairs (a TPDO's sample); KeyError if absent."""
        values = self._values
        return [values[key] for key in keys]

    def put(self, index: int, subindex: int, value: Value) -> None:
        """Set a drive-owned value (statusword, actual values, ...) without hooks.

        The value must still fit the object's data type (EncodeError otherwise).
        """
        key = (index, subindex)
        bounds = self._int_ranges.get(key)
        if bounds is not None and type(value) is int:  # (not a bool, nor an int subclass)
            if not bounds[0] <= value <= bounds[1]:
                encode_value(self._od.entry(index, subindex).data_type, value)  # raises
        else:
            encode_value(self._od.entry(index, subindex).data_type, value)
        self._values[key] = value
        self.changes += 1

    # -- SDO access -----------------------------------------------------------------------
    def entry(self, index: int, subindex: int) -> ObjectEntry:
        """The entry, or the abort for a missing object (0x06020000) or subindex (0x06090011)."""
        if not self._od.has_index(index):
            raise SdoAbortError(AbortCode.OBJECT_DOES_NOT_EXIST, index, subindex)
        if (index, subindex) not in self._od:
            raise SdoAbortError(AbortCode.SUBINDEX_DOES_NOT_EXIST, index, subindex)
        return self._od.entry(index, subindex)

    def upload(self, index: int, subindex: int) -> bytes:
        """The encoded value for an SDO upload; aborts 0x06020000, 0x06090011, 0x06010001."""
        entry = self.entry(index, subindex)
        if not entry.access.readable:
            raise SdoAbortError(AbortCode.READ_WRITE_ONLY_OBJECT, index, subindex)
        return encode_value(entry.data_type, self._values[(index, subindex)])

    def check_download(self, index: int, subindex: int, size: int | None) -> ObjectEntry:
        """Checks an SDO server can make when a download starts (size in bytes, if known)."""
        entry = self.entry(index, subindex)
        if not entry.access.writable:
            raise SdoAbortError(AbortCode.WRITE_READ_ONLY_OBJECT, index, subindex)
        if size is not None:
            self._check_length(entry, size)
        return entry

    def download(self, index: int, subindex: int, data: bytes) -> None:
        """Write an SDO download's bytes with every check, then the hooks."""
        entry = self.check_download(index, subindex, len(data))
        try:
            value = decode_value(entry.data_type, data)
        except CodecError as err:
            raise SdoAbortError(AbortCode.INVALID_VALUE, index, subindex, str(err)) from err
        self.write(entry, value)

    def write(self, entry: ObjectEntry, value: Value, *, checked: bool = False) -> None:
        """Write a decoded value: EDS limits, the object-specific validator, store, effect.

        Used by SDO downloads and by RPDOs (whose mapped objects are writable by construction);
        ``checked``: the caller has just passed the value through :meth:`check` (an RPDO checks
        all its values before it writes any).
        """
        if not checked:
            self.check(entry, value)
        self._values[(entry.index, entry.subindex)] = value
        self.changes += 1
        self._effect(entry, value)

    def check(self, entry: ObjectEntry, value: Value) -> None:
        """Every value check of :meth:`write`, without writing."""
        if isinstance(value, int):
            if entry.high is not None and value > entry.high:
                raise SdoAbortError(AbortCode.VALUE_TOO_HIGH, entry.index, entry.subindex)
            if entry.low is not None and value < entry.low:
                raise SdoAbortError(AbortCode.VALUE_TOO_LOW, entry.index, entry.subindex)
        self._validate(entry, value)

    @staticmethod
    def _check_length(entry: ObjectEntry, size: int) -> None:
        expected = entry.size
        if expected is None:
            if size > MAX_VARIABLE_LENGTH:
                raise SdoAbortError(AbortCode.LENGTH_TOO_HIGH, entry.index, entry.subindex)
            return
        if size > expected:
            raise SdoAbortError(AbortCode.LENGTH_TOO_HIGH, entry.index, entry.subindex)
        if size < expected:
            raise SdoAbortError(AbortCode.LENGTH_TOO_LOW, entry.index, entry.subindex)

    def size(self, index: int, subindex: int) -> int | None:
        """Encoded size [bytes] of an object, None if variable; aborts if it does not exist."""
        return self.entry(index, subindex).size
