"""A result's dataclasses as one flat JSON object and back, derived from their fields.

Each field of a result dataclass is a JSON key of the flat object: its name, or the key given
with :func:`key` (``{prefix}`` in it is the prefix of the nested result it belongs to). A field
holding a nested result dataclass is flattened in place (:func:`nested`, with a prefix for its
keys); a tuple of result dataclasses is a list of objects. Reading back (:func:`from_flat`)
checks every value against the field's type: ``bool``, ``int``, ``float``, ``str``, a
``Literal`` of strings, any of them ``| None``.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any, Literal, TypeVar

from hil.analysis import json_values as jv

__all__ = ["JsonValue", "from_flat", "key", "nested", "to_flat"]

JsonValue = None | bool | int | float | str | list[Any] | dict[str, Any]
T = TypeVar("T")

_KEY = "hil.analysis.flat.key"
_PREFIX = "hil.analysis.flat.prefix"


def key(template: str, **field_args: Any) -> Any:
    """A field whose JSON key is ``template`` (``{prefix}``: its nested result's prefix)."""
    return dataclasses.field(metadata={_KEY: template}, **field_args)


def nested(prefix: str = "", **field_args: Any) -> Any:
    """A field holding a nested result, flattened with ``prefix`` in its keys."""
    return dataclasses.field(metadata={_PREFIX: prefix}, **field_args)


def _key(f: dataclasses.Field[Any], prefix: str) -> str:
    return str(f.metadata.get(_KEY, f.name)).format(prefix=prefix)


def to_flat(result: object, prefix: str = "") -> dict[str, JsonValue]:
    """The flat JSON object of a result dataclass, keys in field order."""
    out: dict[str, JsonValue] = {}
    for f in dataclasses.fields(result):  # type: ignore[arg-type]
        value = getattr(result, f.name)
        if _PREFIX in f.metadata:
            out.update(to_flat(value, str(f.metadata[_PREFIX])))
        elif isinstance(value, tuple):
            out[_key(f, prefix)] = [to_flat(v) for v in value]
        else:
            out[_key(f, prefix)] = value
    return out


def from_flat(cls: type[T], data: Mapping[str, Any], prefix: str = "") -> T:
    """The result dataclass ``cls`` read back from :func:`to_flat`'s object.

    :raises kernel.errors.ConfigError: a key is missing or its value has the wrong type.
    """
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        hint = hints[f.name]
        if _PREFIX in f.metadata:
            values[f.name] = from_flat(hint, data, str(f.metadata[_PREFIX]))
        else:
            values[f.name] = _read(hint, data, _key(f, prefix))
    return cls(**values)


def _read(hint: Any, data: Mapping[str, Any], name: str) -> Any:
    """``data[name]`` checked against the type ``hint``."""
    args = typing.get_args(hint)
    optional = typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in args
    if optional:
        (hint,) = [a for a in args if a is not type(None)]
        args = typing.get_args(hint)
    origin = typing.get_origin(hint)
    if origin is tuple:
        return tuple(from_flat(args[0], obj) for obj in jv.objects(data, name))
    if origin is Literal:
        choices = tuple(args)
        return (jv.optional_text if optional else jv.text)(data, name, choices)
    readers: dict[Any, tuple[Any, Any]] = {
        bool: (jv.flag, None),
        int: (jv.integer, jv.optional_integer),
        float: (jv.number, jv.optional_number),
        str: (jv.text, jv.optional_text),
    }
    plain, maybe = readers[hint]
    reader = maybe if optional else plain
    assert reader is not None, f"{name}: an optional flag is not a result field"
    return reader(data, name)
