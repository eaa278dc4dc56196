"""Strict reading of TOML tables: every key checked, every error names file, key and range.

Used by the plant presets, the trial files and the identified compensator parameters: a
:class:`Table` hands out typed values (checked by :mod:`kernel.params`), remembers which keys
were read, and :meth:`Table.finish` rejects the keys nobody asked for, so a misspelt key never
passes silently.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from kernel.errors import ConfigError
from kernel.params import check_integer, check_number


class ShippedFiles:
    """TOML files shipped in a package folder, found by name (or passed through as a path).

    ``what`` names them in errors ("plant preset", "trial").
    """

    def __init__(self, package: str, folder: str, what: str) -> None:
        self.package, self.folder, self.what = package, folder, what

    def names(self) -> list[str]:
        """The shipped names, sorted."""
        files = resources.files(self.package) / self.folder
        return sorted(p.name[: -len(".toml")] for p in files.iterdir() if p.name.endswith(".toml"))

    def path(self, name: str) -> Path:
        """The file of a shipped name, or ``name`` itself when it ends in ``.toml``."""
        if name.endswith(".toml"):
            return Path(name)
        names = self.names()
        if name not in names:
            raise ConfigError(
                f"{self.what}s", name, f"unknown {self.what}; available: {', '.join(names)}"
            )
        return Path(str(resources.files(self.package) / self.folder / f"{name}.toml"))


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file, turning I/O and syntax errors into one-line ConfigErrors."""
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError as err:
        raise ConfigError(str(path), "-", "file not found") from err
    except OSError as err:
        raise ConfigError(str(path), "-", f"cannot be read ({err.strerror})") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(str(path), "-", f"not valid TOML ({err})") from err


def deep_merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``override``'s values in, tables merged recursively (key by key), any
    other value replaced; neither argument is changed."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


class Table:
    """A view of one TOML table with typed, range-checked getters.

    ``source`` is the file name, ``prefix`` the dotted path of this table within it.
    """

    def __init__(self, data: Mapping[str, Any], source: str, prefix: str = "") -> None:
        self._data = data
        self._source = source
        self._prefix = prefix
        self._used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self._prefix}.{name}" if self._prefix else name

    def error(self, name: str, expected: str) -> ConfigError:
        return ConfigError(self._source, self.key(name), expected)

    def has(self, name: str) -> bool:
        return name in self._data

    def raw(self, name: str) -> Any:
        """The value as parsed, unchecked (marks the key as read): for a caller that hands
        it to a factory which checks it."""
        self._used.add(name)
        return self._data[name]

    def _raw(self, name: str, default: Any) -> Any:
        self._used.add(name)
        if name in self._data:
            return self._data[name]
        if default is _REQUIRED:
            raise self.error(name, "missing (required)")
        return default

    def number(
        self,
        name: str,
        default: float | None = None,
        *,
        at_least: float | None = None,
        above: float | None = None,
        at_most: float | None = None,
        below: float | None = None,
        unit: str = "",
    ) -> float:
        """A finite real number within the bounds (:func:`kernel.params.check_number`)."""
        value = self._raw(name, _REQUIRED if default is None else default)
        return check_number(
            self._source, self.key(name), value, unit,
            at_least=at_least, above=above, at_most=at_most, below=below,
        )  # fmt: skip

    def integer(
        self,
        name: str,
        default: int | None = None,
        *,
        at_least: int | None = None,
        at_most: int | None = None,
    ) -> int:
        """An integer within the bounds (:func:`kernel.params.check_integer`); TOML says what
        an integer is, so ``2.0`` is refused here."""
        value = self._raw(name, _REQUIRED if default is None else default)
        return check_integer(
            self._source, self.key(name), value, at_least=at_least, at_most=at_most, strict=True
        )

    def boolean(self, name: str, default: bool | None = None) -> bool:
        value = self._raw(name, _REQUIRED if default is None else default)
        if not isinstance(value, bool):
            raise self.error(name, f"true or false, got {value!r}")
        return value

    def string(
        self, name: str, default: str | None = None, *, choices: Sequence[str] | None = None
    ) -> str:
        value = self._raw(name, _REQUIRED if default is None else default)
        if not isinstance(value, str):
            raise self.error(name, f"a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(name, f"{value!r} is not one of: {', '.join(choices)}")
        return value

    def numbers(
        self,
        name: str,
        default: Sequence[float] | None = None,
        *,
        length: int | None = None,
        min_length: int = 0,
        at_least: float | None = None,
        above: float | None = None,
        unit: str = "",
    ) -> tuple[float, ...]:
        """Finite numbers within the bounds, ``length`` of them or at least ``min_length``."""
        value = self._raw(name, _REQUIRED if default is None else default)
        if not isinstance(value, list | tuple):
            raise self.error(name, f"a list of numbers, got {value!r}")
        if length is not None and len(value) != length:
            raise self.error(name, f"{length} numbers, got {len(value)}")
        if len(value) < min_length:
            raise self.error(name, f"at least {min_length} number(s), got {len(value)}")
        key = self.key(name)
        return tuple(
            check_number(self._source, f"{key}[{i}]", v, unit, at_least=at_least, above=above)
            for i, v in enumerate(value)
        )

    def table(self, name: str, *, required: bool = True) -> Table | None:
        value = self._raw(name, _REQUIRED if required else None)
        if value is None:
            return None
        if not isinstance(value, Mapping):
            raise self.error(name, f"a table, got {value!r}")
        return Table(value, self._source, self.key(name))

    def tables(self, name: str) -> list[Table]:
        """An array of tables (may be empty or absent)."""
        value = self._raw(name, [])
        if not isinstance(value, list) or any(not isinstance(v, Mapping) for v in value):
            raise self.error(name, "an array of tables")
        return [Table(v, self._source, f"{self.key(name)}[{i}]") for i, v in enumerate(value)]

    def names(self) -> list[str]:
        return list(self._data)

    def finish(self) -> None:
        """Reject keys that were never read (misspellings, keys of another model)."""
        unknown = [k for k in self._data if k not in self._used]
        if unknown:
            raise self.error(unknown[0], "unknown key")


_REQUIRED: Any = object()
