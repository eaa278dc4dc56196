"""Typed values out of a parsed JSON object, for reading results back; a wrong or missing
value raises :class:`kernel.errors.ConfigError` naming the key."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Final

from kernel.errors import ConfigError

__all__ = [
    "flag",
    "integer",
    "number",
    "objects",
    "optional_integer",
    "optional_number",
    "optional_text",
    "text",
]

#: Source named in the errors.
SOURCE: Final = "analysis JSON"


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _get(
    data: Mapping[str, Any], key: str, expected: str, ok: Callable[[object], bool], optional: bool
) -> Any:
    expected += " or null" if optional else ""
    if key not in data:
        raise ConfigError(SOURCE, key, f"{expected}, missing")
    value = data[key]
    if (value is None and optional) or ok(value):
        return value
    raise ConfigError(SOURCE, key, f"{expected}, got {value!r}")


def number(data: Mapping[str, Any], key: str) -> float:
    """``data[key]``, an int or float, as a float."""
    return float(_get(data, key, "a number", _is_number, False))


def optional_number(data: Mapping[str, Any], key: str) -> float | None:
    """``data[key]``, an int, a float or null, as a float or None."""
    value = _get(data, key, "a number", _is_number, True)
    return None if value is None else float(value)


def integer(data: Mapping[str, Any], key: str) -> int:
    """``data[key]``, an int (not a bool)."""
    return int(_get(data, key, "an integer", _is_integer, False))


def optional_integer(data: Mapping[str, Any], key: str) -> int | None:
    """``data[key]``, an int or null."""
    value = _get(data, key, "an integer", _is_integer, True)
    return None if value is None else int(value)


def flag(data: Mapping[str, Any], key: str) -> bool:
    """``data[key]``, true or false."""
    return bool(_get(data, key, "true or false", lambda v: isinstance(v, bool), False))


def _string(choices: tuple[str, ...]) -> tuple[str, Callable[[object], bool]]:
    if not choices:
        return "a string", lambda v: isinstance(v, str)
    return f"one of {', '.join(map(repr, choices))}", lambda v: v in choices


def text(data: Mapping[str, Any], key: str, choices: tuple[str, ...] = ()) -> str:
    """``data[key]``, a string (one of ``choices`` if any are given)."""
    return str(_get(data, key, *_string(choices), False))


def optional_text(data: Mapping[str, Any], key: str, choices: tuple[str, ...] = ()) -> str | None:
    """``data[key]``, a string (one of ``choices`` if any are given) or null."""
    value = _get(data, key, *_string(choices), True)
    return None if value is None else str(value)


def objects(data: Mapping[str, Any], key: str) -> list[Mapping[str, Any]]:
    """``data[key]``, a list of JSON objects."""

    def ok(value: object) -> bool:
        return isinstance(value, list) and all(isinstance(v, dict) for v in value)

    return list(_get(data, key, "a list of objects", ok, False))
