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
    "fields_of",
    "flag",
    "from_values",
    "integer",
    "octets",
    "quantity",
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


def _integer(value: object) -> int:
    if isinstance(value, bool):
        raise TypeError(f"an integer expected, got {value!r}")
    return operator.index(value)  # type: ignore[arg-type]


def _optional_integer(value: object) -> int | None:
    return None if value is None else _integer(value)


def _boolean(value: object) -> bool:
    if not isinstance(value, bool):
        raise TypeError(f"true or false expected, got {value!r}")
    return value


def _bytes(value: object) -> bytes:
    if not isinstance(value, bytes | bytearray | memoryview):
        raise TypeError(f"bytes expected, got {value!r}")
    return bytes(value)


def _text(value: object) -> str:
    if not isinstance(value, str):
        raise TypeError(f"a string expected, got {value!r}")
    return value


_CONVERT: Final[dict[Kind, Callable[[object], Any]]] = {
    Kind.INT: _integer,
    Kind.OPTIONAL_INT: _optional_integer,
    Kind.FLOAT: _real,
    Kind.BOOL: _boolean,
    Kind.HEX: _bytes,
    Kind.CHOICE: _text,
}


def from_values(record_type: type[R], values: Sequence[object]) -> R:
    """A record from its field values in declaration order, each checked and converted to its
    kind (an int or float for a quantity, an int for an integer, ...).

    :raises TypeError, ValueError: for a value of the wrong kind, a choice not among the
        field's, or a wrong number of values.
    """
    specs = fields_of(record_type)
    if len(values) != len(specs):
        raise ValueError(f"{len(specs)} values expected, got {len(values)}")
    kwargs = {s.name: _CONVERT[s.kind](v) for s, v in zip(specs, values, strict=True)}
    for s in specs:
        if s.choices and kwargs[s.name] not in s.choices:
            raise ValueError(f"{s.name}: one of {', '.join(s.choices)} expected")
    return record_type(**kwargs)
