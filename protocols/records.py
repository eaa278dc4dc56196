"""Records that describe themselves: frozen dataclasses whose fields carry kind, unit and meaning.

A record is declared once, field by field, with the helpers below (:func:`quantity` for an SI
value, :func:`integer`, :func:`flag`, :func:`octets`, :func:`choice`); everything else is derived
from :func:`fields_of`: the recording's JSON schema and JSON text (:mod:`hil.recording.schemas`),
the reader's columns, the packing of the drive's ground-truth stream (:mod:`protocols.truth`).
Adding a field to a record is one line in one place.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Sequence
from dataclasses import MISSING, dataclass, field, fields
from enum import Enum
from typing import Any, Final, TypeVar

__all__ = [
    "FieldSpec",
    "Kind",
    "choice",
    "choice_check",
    "fields_of",
    "flag",
    "integer",
    "integer_check",
    "octets",
    "quantity",
    "record_decoder",
    "value_check",
]

_SPEC: Final = "protocols.records"  # the key of a field's metadata
_FIELDS: dict[type[Any], tuple[FieldSpec, ...]] = {}  # fields_of, by record class
R = TypeVar("R")


class Kind(Enum):
    """How a field's value is represented (in JSON and in the reader's columns)."""

    INT = "integer"  # JSON integer; column int64
    OPTIONAL_INT = "integer or null"  # JSON integer or null; column int64, -1 for null
    FLOAT = "number"  # JSON number, null when not finite; column float64, NaN for null
    BOOL = "boolean"  # JSON true/false; column bool
    HEX = "hex string"  # bytes as lower-case hex; column object (bytes)
    CHOICE = "one of its choices"  # a string of a fixed set; column of str


@dataclass(frozen=True)
class FieldSpec:
    """One field of a record.

    :param name: attribute, JSON key and reader column.
    :param kind: representation.
    :param meaning: what the value is.
    :param unit: SI unit of a :attr:`Kind.FLOAT` quantity (``"m"``, ``"N m"``, ...).
    :param minimum: smallest allowed integer, if any.
    :param maximum: largest allowed integer, if any.
    :param choices: the allowed strings of a :attr:`Kind.CHOICE` field.
    """

    name: str
    kind: Kind
    meaning: str
    unit: str = ""
    minimum: int | None = None
    maximum: int | None = None
    choices: tuple[str, ...] = ()

    @property
    def description(self) -> str:
        """The meaning with the unit in brackets (and, for numbers, that null means not finite)."""
        if self.kind is Kind.FLOAT:
            return f"{self.meaning} [{self.unit}]; null when not finite"
        return f"{self.meaning} [{self.unit}]" if self.unit else self.meaning


def _declared(spec: FieldSpec, default: object) -> Any:
    if default is MISSING:
        return field(metadata={_SPEC: spec})
    return field(default=default, metadata={_SPEC: spec})


def quantity(unit: str, meaning: str, *, default: float | Any = MISSING) -> Any:
    """A float field holding an SI quantity in ``unit``."""
    return _declared(FieldSpec("", Kind.FLOAT, meaning, unit), default)


def integer(
    meaning: str,
    *,
    minimum: int | None = None,
    maximum: int | None = None,
    optional: bool = False,
    default: int | Any | None = MISSING,
) -> Any:
    """An int field (``optional``: int or None) within ``minimum``..``maximum``."""
    kind = Kind.OPTIONAL_INT if optional else Kind.INT
    return _declared(FieldSpec("", kind, meaning, minimum=minimum, maximum=maximum), default)


def flag(meaning: str, *, default: bool | Any = MISSING) -> Any:
    """A bool field."""
    return _declared(FieldSpec("", Kind.BOOL, meaning), default)


def octets(meaning: str, *, default: bytes | Any = MISSING) -> Any:
    """A bytes field (lower-case hex in JSON)."""
    return _declared(FieldSpec("", Kind.HEX, meaning), default)


def choice(meaning: str, choices: Sequence[str], *, default: str | Any = MISSING) -> Any:
    """A str field holding one of ``choices`` (a :class:`enum.StrEnum` member is one)."""
    return _declared(FieldSpec("", Kind.CHOICE, meaning, choices=tuple(map(str, choices))), default)


def fields_of(record_type: type[Any]) -> tuple[FieldSpec, ...]:
    """The declared fields of a record class, in declaration order (a base class's first).

    :raises TypeError: if a field was not declared with one of this module's helpers.
    """
    known = _FIELDS.get(record_type)
    if known is not None:
        return known
    specs = []
    for f in fields(record_type):
        spec = f.metadata.get(_SPEC)
        if not isinstance(spec, FieldSpec):
            raise TypeError(f"{record_type.__name__}.{f.name} is not a declared record field")
        specs.append(FieldSpec(f.name, spec.kind, spec.meaning, spec.unit, spec.minimum,
                               spec.maximum, spec.choices))  # fmt: skip
    _FIELDS[record_type] = declared = tuple(specs)
    return declared


def _real(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"a number expected, got {value!r}")
    return float(value)


def _boolean(value: object) -> bool:
    if not isinstance(value, bool):
        raise TypeError(f"true or false expected, got {value!r}")
    return value


def _bytes(value: object) -> bytes:
    if not isinstance(value, bytes | bytearray | memoryview):
        raise TypeError(f"bytes expected, got {value!r}")
    return bytes(value)


def integer_check(spec: FieldSpec) -> Callable[[object], int | None]:
    """The check of an integer field's value: an int (not a bool) within the field's bounds,
    or None where the field is optional.

    :raises TypeError: for a value that is no integer; ValueError: for one out of bounds.
    """
    low, high, optional = spec.minimum, spec.maximum, spec.kind is Kind.OPTIONAL_INT

    def check(value: object) -> int | None:
        if value is None and optional:
            return None
        if isinstance(value, bool):
            raise TypeError(f"{spec.name}: an integer expected, got {value!r}")
        number = operator.index(value)  # type: ignore[arg-type]
        if (low is not None and number < low) or (high is not None and number > high):
            raise ValueError(f"{spec.name}: {number} is outside [{low}, {high}]")
        return number

    return check


def choice_check(spec: FieldSpec) -> Callable[[object], str]:
    """The check of a choice field's value: one of its choices, returned as that choice's own
    string (an enum member gives its value)."""
    by_value = {c: c for c in spec.choices}

    def check(value: object) -> str:
        try:
            return by_value[value]  # type: ignore[index]
        except (KeyError, TypeError):
            raise ValueError(
                f"{spec.name}: one of {', '.join(spec.choices)} expected, got {value!r}"
            ) from None

    return check


def value_check(spec: FieldSpec) -> Callable[[object], Any]:
    """A field's value checked and converted to its kind (an int or float for a quantity, an
    int within bounds for an integer, ...)."""
    if spec.kind in (Kind.INT, Kind.OPTIONAL_INT):
        return integer_check(spec)
    if spec.kind is Kind.CHOICE:
        return choice_check(spec)
    return {Kind.FLOAT: _real, Kind.BOOL: _boolean, Kind.HEX: _bytes}[spec.kind]


def _checked(spec: FieldSpec, i: int) -> str:
    """The expression of value ``i`` checked: a float or a plain in-bounds int passes as it is,
    anything else goes through ``check_i`` (which converts or raises)."""
    value, check = f"values[{i}]", f"check_{i}({f'values[{i}]'})"
    if spec.kind is Kind.FLOAT:
        return f"({value} if type({value}) is float else {check})"
    if spec.kind is Kind.INT:
        bounds = [f"{spec.minimum} <= {value}"] if spec.minimum is not None else []
        bounds += [f"{value} <= {spec.maximum}"] if spec.maximum is not None else []
        passes = " and ".join([f"type({value}) is int", *bounds])
        return f"({value} if {passes} else {check})"
    return check


def record_decoder(record_type: type[R]) -> Callable[[Sequence[object]], R]:
    """A function making a record from its field values in declaration order (as a stream
    carries them), each checked by :func:`value_check`: one call of the record's constructor
    with every value checked in place, built once (streams decode every cycle's records).

    :raises TypeError, ValueError: (from the function) for a value of the wrong kind, out of
        bounds, or a wrong number of values.
    """
    specs = fields_of(record_type)
    scope: dict[str, Any] = {"record": record_type}
    arguments = []
    for i, spec in enumerate(specs):
        scope[f"check_{i}"] = value_check(spec)
        arguments.append(f"{spec.name}={_checked(spec, i)}")
    source = (
        "def decode(values):\n"
        f"    if len(values) != {len(specs)}:\n"
        f"        raise ValueError(f'{len(specs)} values expected, got {{len(values)}}')\n"
        f"    return record({', '.join(arguments)})\n"
    )
    exec(compile(source, f"<decoder of {record_type.__name__}>", "exec"), scope)
    decode: Callable[[Sequence[object]], R] = scope["decode"]
    return decode
