"""Plant overrides: one trial's changes to the emulated plant, which the compensator never sees.

Keys are dotted paths relative to an axis table of a plant preset (``[axes.NAME]``, after
``inherit``): ``friction.positive.coulomb = 36.0`` replaces that value, and it must be a value
the preset has. Five scale keys multiply (factors > 0, after the replacements):

- ``friction.coulomb_scale``: ``coulomb`` of both Stribeck sides; rolling model: its amplitude
- ``friction.static_scale``: ``static`` of both sides
- ``friction.viscous_scale``: ``viscous`` of both sides; rolling model: its ``viscous``
- ``friction.stiffness_scale``: GMS ``stiffnesses``, LuGre ``sigma0``; rolling model:
  ``presliding_displacement`` divided by the factor (stiffer presliding)
- ``mass_scale``: ``transmission.load_mass``

They are applied to the axis table as parsed TOML, so the preset's own parser checks every
value; :meth:`PlantOverrides.explain` turns its error into one that names the override.
"""

from __future__ import annotations

import copy
import json
import math
import re
from collections.abc import Iterator, Mapping
from typing import Any

from kernel.errors import ConfigError
from kernel.params import check_number

__all__ = ["SCALES", "PlantOverrides", "parse_overrides"]

Scalar = bool | int | float | str
Value = Scalar | tuple[Scalar, ...]

SCALES: Mapping[str, str] = {
    "friction.coulomb_scale": "scales coulomb of both sides (rolling: the amplitude)",
    "friction.static_scale": "scales static of both sides (static, lugre, gms)",
    "friction.viscous_scale": "scales viscous of both sides (rolling: its viscous)",
    "friction.stiffness_scale": "scales the gms stiffnesses, lugre sigma0 (rolling: divides "
    "presliding_displacement)",
    "mass_scale": "scales transmission.load_mass",
}
"""The scale keys and what each does."""

_STRIBECK = ("static", "lugre", "gms")


def _sides(leaf: str) -> tuple[str, ...]:
    return (f"friction.positive.{leaf}", f"friction.negative.{leaf}")


_TARGETS: Mapping[str, Mapping[str, tuple[tuple[str, ...], bool]]] = {
    "friction.coulomb_scale": {
        "stribeck": (_sides("coulomb"), False),
        "rolling": (("friction.rolling.amplitude", "friction.rolling.amplitude_torque"), False),
    },
    "friction.static_scale": {"stribeck": (_sides("static"), False)},
    "friction.viscous_scale": {
        "stribeck": (_sides("viscous"), False),
        "rolling": (("friction.rolling.viscous",), False),
    },
    "friction.stiffness_scale": {
        "gms": (("friction.gms.stiffnesses",), False),
        "lugre": (("friction.lugre.sigma0",), False),
        "rolling": (("friction.rolling.presliding_displacement",), True),
    },
    "mass_scale": {"any": (("transmission.load_mass",), False)},
}
"""Scale key -> friction model (or "stribeck" for the three that have the Stribeck curve, "any")
-> the keys it may scale and whether it divides them."""

_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_INDEX = re.compile(r"\[\d+\]$")
_MISSING: Any = object()


class PlantOverrides(Mapping[str, Value]):
    """Checked, frozen overrides: dotted key -> value (lists become tuples).

    ``source`` (the trial file) and ``prefix`` (``plant_overrides``; empty for none) name the
    keys in errors: ``trial.toml: 'plant_overrides.friction.coulomb_scale': ...``.
    """

    __slots__ = ("_values", "prefix", "source")
    _values: dict[str, Value]
    prefix: str
    source: str

    def __init__(
        self,
        values: Mapping[str, object] | None = None,
        source: str = "plant overrides",
        prefix: str = "plant_overrides",
    ) -> None:
        object.__setattr__(self, "source", source)
        object.__setattr__(self, "prefix", prefix)
        checked = {key: self._checked(key, value) for key, value in (values or {}).items()}
        object.__setattr__(self, "_values", dict(sorted(checked.items())))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("PlantOverrides is frozen")

    def __getitem__(self, key: str) -> Value:
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __hash__(self) -> int:
        return hash(frozenset(self._values.items()))

    def __reduce__(self) -> tuple[type[PlantOverrides], tuple[dict[str, Value], str, str]]:
        return PlantOverrides, (self._values, self.source, self.prefix)  # copies and pickles

    def __repr__(self) -> str:
        return f"PlantOverrides({self._values!r})"

    def key(self, dotted: str) -> str:
        """How ``dotted`` is named in errors (with the prefix)."""
        return f"{self.prefix}.{dotted}" if self.prefix else dotted

    def error(self, dotted: str, expected: str) -> ConfigError:
        return ConfigError(self.source, self.key(dotted), expected)

    def _checked(self, key: object, value: object) -> Value:
        if not isinstance(key, str) or not _KEY.fullmatch(key):
            raise ConfigError(
                self.source,
                self.key(str(key)),
                "a dotted key of a plant axis table (e.g. friction.positive.coulomb)",
            )
        if key in SCALES:
            return check_number(self.source, self.key(key), value, above=0.0)
        if key.endswith("_scale"):
            raise self.error(key, f"unknown scale key; the scale keys are: {', '.join(SCALES)}")
        if isinstance(value, list | tuple):
            return tuple(self._scalar(key, v) for v in value)
        return self._scalar(key, value)

    def _scalar(self, key: str, value: object) -> Scalar:
        if isinstance(value, float) and not math.isfinite(value):
            raise self.error(key, f"a finite number, got {value!r}")
        if not isinstance(value, bool | int | float | str):
            raise self.error(key, f"a number, string, boolean or list of them, got {value!r}")
        return value

    # -- applying ---------------------------------------------------------------------------

    def apply(self, axis_table: Mapping[str, Any], *, where: str = "the plant") -> dict[str, Any]:
        """A copy of ``axis_table`` (parsed TOML, ``inherit`` merged) with the replacements,
        then the scales; ``where`` names the plant axis in errors.

        :raises ConfigError: naming the override key, for a replacement of a value the table
            does not have (with what it has there) and for a scale with nothing to scale.
        """
        return self._apply(axis_table, where)[0]

    def _apply(
        self, axis_table: Mapping[str, Any], where: str
    ) -> tuple[dict[str, Any], dict[str, tuple[str, ...]]]:
        """The changed table and, per override key, the dotted keys it changed."""
        out = copy.deepcopy(dict(axis_table))
        touched: dict[str, tuple[str, ...]] = {}
        for key, value in self._values.items():
            if key not in SCALES:
                parent, leaf = self._leaf(out, key, where)
                parent[leaf] = list(value) if isinstance(value, tuple) else value
                touched[key] = (key,)
        for key in SCALES:
            factor = self._values.get(key)
            if isinstance(factor, float):  # checked: every scale is a float > 0
                touched[key] = self._scale(out, key, factor, where)
        return out, touched

    def _leaf(self, table: dict[str, Any], key: str, where: str) -> tuple[dict[str, Any], str]:
        """The table holding the value ``key`` names, and the value's name in it."""
        *path, leaf = key.split(".")
        node, done = table, ""
        for part in path:
            child = node.get(part, _MISSING)
            if not isinstance(child, dict):
                if child is not _MISSING:
                    named = _named(done, part)
                    raise self.error(key, f"{named} is a value in {where}, not a table")
                break
            node, done = child, _named(done, part)
        else:
            if isinstance(node.get(leaf), dict):
                names = ", ".join(f"{key}.{k}" for k in node[leaf])
                raise self.error(key, f"is a table in {where}; override its values: {names}")
            if leaf in node:
                return node, leaf
        here = f"{done} has" if done else "the axis table has"
        raise self.error(key, f"no such value in {where}; {here}: {', '.join(node) or 'nothing'}")

    def _scale(self, table: dict[str, Any], key: str, factor: float, where: str) -> tuple[str, ...]:
        friction = table.get("friction")
        model = friction.get("model") if isinstance(friction, Mapping) else None
        by_model = _TARGETS[key]
        group = "stribeck" if model in _STRIBECK and "stribeck" in by_model else model
        paths, divide = by_model.get(str(group), by_model.get("any", ((), False)))
        present = tuple(p for p in paths if _lookup(table, p) is not _MISSING)
        if not paths:
            raise self.error(
                key, f"nothing to scale in {where} (friction model {model!r}): {SCALES[key]}"
            )
        if not present:
            raise self.error(key, f"nothing to scale in {where}: it gives no {' or '.join(paths)}")
        ratio = 1.0 / factor if divide else factor
        for path in present:
            *parents, leaf = path.split(".")
            node = table
            for part in parents:
                node = node[part]
            node[leaf] = _scaled(node[leaf], ratio)
        return present

    def explain(
        self, err: ConfigError, axis_table: Mapping[str, Any], axis_key: str, where: str
    ) -> ConfigError:
        """The preset parser's ``err`` for the axis ``axis_key`` (``axes.z``) once the
        overrides were applied to ``axis_table``, as an error of the override that caused it:
        the one that set the failing value, else one that changed a value beside it, else all.
        """
        _, touched = self._apply(axis_table, where)
        path = err.key.removeprefix(f"{axis_key}.") if err.key.startswith(f"{axis_key}.") else ""
        value = _INDEX.sub("", path)
        # replacements before scales: the more specific culprit
        order = sorted(touched, key=lambda k: k in SCALES)
        for key in order:
            if value in touched[key]:
                at = "" if path == key else f", {path}"
                return self.error(key, f"{err.expected} ({where}{at})")
        table = value.rpartition(".")[0]
        for key in order:
            if any(t.rpartition(".")[0] == table for t in touched[key]):
                return self.error(key, f"makes {where} invalid: '{path}': {err.expected}")
        keys = ", ".join(self._values)
        name = self.key(next(iter(self._values))) if len(self) == 1 else self.prefix or "-"
        failing = f"'{path}'" if path else f"'{err.key}'"
        return ConfigError(
            self.source, name, f"({keys}) make {where} invalid: {failing}: {err.expected}"
        )

    # -- the process boundary ---------------------------------------------------------------

    def to_json(self) -> str:
        """One line of JSON, ``{"dotted.key": value, ...}`` (:meth:`from_json`)."""
        data = {k: list(v) if isinstance(v, tuple) else v for k, v in self._values.items()}
        return json.dumps(data, sort_keys=True, allow_nan=False)

    @classmethod
    def from_json(
        cls, text: str, source: str = "--plant-overrides", prefix: str = ""
    ) -> PlantOverrides:
        """The overrides :meth:`to_json` wrote (or an operator typed), checked again.

        :raises ConfigError: for anything but one JSON object of such keys (no duplicates, no
            NaN or infinities).
        """

        def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
            seen: dict[str, Any] = {}
            for k, v in items:
                if k in seen:
                    raise ValueError(f"key {k!r} given twice")
                seen[k] = v
            return seen

        def constant(name: str) -> float:
            raise ValueError(f"{name} is not a number here")

        try:
            data = json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
        except ValueError as err:
            raise ConfigError(source, prefix or "-", f"a JSON object of overrides ({err})") from err
        if not isinstance(data, dict):
            raise ConfigError(source, prefix or "-", f"a JSON object of overrides, got {text!r}")
        return parse_overrides(data, source, prefix)


def parse_overrides(
    raw: Mapping[str, Any], source: str, prefix: str = "plant_overrides"
) -> PlantOverrides:
    """Overrides from a TOML table (or a JSON object) named ``prefix`` in ``source``.

    Quoted dotted keys (``"friction.coulomb_scale" = 1.1``) and nested tables
    (``friction.coulomb_scale = 1.1``, which TOML nests) are the same; lists are values.

    :raises ConfigError: naming ``prefix.KEY`` for a malformed key or value, a key given twice
        or an empty table.
    """
    if not isinstance(raw, Mapping):
        raise ConfigError(source, prefix or "-", f"a table of overrides, got {raw!r}")
    flat: dict[str, object] = {}

    def walk(table: Mapping[str, Any], path: str) -> None:
        for name, value in table.items():
            dotted = f"{path}.{name}" if path else str(name)
            if isinstance(value, Mapping):
                if not value:
                    raise ConfigError(source, _named(prefix, dotted), "an empty table")
                walk(value, dotted)
            elif dotted in flat:
                raise ConfigError(source, _named(prefix, dotted), "given twice")
            else:
                flat[dotted] = value

    walk(raw, "")
    return PlantOverrides(flat, source, prefix)


def _named(prefix: str, dotted: str) -> str:
    return f"{prefix}.{dotted}" if prefix else dotted


def _lookup(table: Mapping[str, Any], dotted: str) -> Any:
    node: Any = table
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return _MISSING
        node = node[part]
    return node


def _scaled(value: Any, ratio: float) -> Any:
    """``value`` times ``ratio`` if it is a number or a list of numbers; else as it is (the
    preset's parser then says what it expected)."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return value * ratio
    if isinstance(value, list) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        return [v * ratio for v in value]
    return value
