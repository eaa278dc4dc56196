"""Sweep files: many trials from one base trial, read strictly from TOML.

A sweep runs a base trial at every point of a grid of parameter values, at several seeds, with
optional random draws per point (Monte Carlo)::

    name = "gms-attraction"        # default: the file's stem
    description = "..."            # optional
    base = "hapticmaster-pd-gms"   # a shipped trial, or a .toml path relative to this file
    seed = {range = [1, 5]}        # 1..5 inclusive; or a list [1, 2, 7]; or one integer;
                                   # default: the base trial's seed
    draw_seed = 0                  # seeds the random draws together with each point's seed

    [grid]                         # the product of these axes, in file order (first: outermost)
    "compensator.gms.attraction" = [5e3, 1e4, 2e4]
    "reference.peak_velocity" = {linspace = [0.05, 0.1, 3]}   # start, stop, count
    "controller.k" = {geomspace = [1e5, 1e6, 4]}              # log-spaced
    duration = [2.0]               # top-level trial keys too

    [random]                       # one draw per point, seeded
    "plant.friction.coulomb_scale" = {normal = [1.0, 0.05]}   # mean, standard deviation
    # also {uniform = [low, high]} and {lognormal = [mu, sigma]} (of the underlying normal)

A key is a dotted path into the base trial's TOML: ``compensator.gms.attraction`` sets
``attraction`` in its ``[compensator.gms]`` table (intermediate tables are created). Two
keys are special: ``plant`` sets the plant preset's name, and ``plant.X`` sets ``X`` (a dotted
key relative to the preset's axis table, e.g. ``friction.coulomb_scale``) in the trial's
``[plant_overrides]`` table. ``name``, ``seed`` and ``output`` cannot be swept (the seed is the
sweep's own ``seed`` key, the runner names the points and their recordings). Unquoted dotted
keys (``compensator.gms.attraction = [...]``, which TOML reads as nested tables) mean the same
as quoted ones.

Points are the product of the grid axes (in file order, the first outermost) and the seeds
(innermost); a point's random values are drawn from a generator seeded with ``draw_seed``,
the point's seed and the key's name, so they repeat whatever order the points run in and do
not depend on the grid values: at one seed every grid point sees the same plant (common
random numbers, so that settings are compared on the same draws). See
:mod:`hil.sweep.points`; :mod:`hil.sweep.trials` turns a point into a checked trial.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.trial.spec import TrialSpec, parse_trial, trial_path
from kernel.errors import ConfigError
from kernel.params import check_integer, check_number
from kernel.tables import ShippedFiles, Table, read_toml

__all__ = [
    "DISTRIBUTIONS",
    "MAX_POINTS",
    "Axis",
    "Draw",
    "Sweep",
    "load_sweep",
    "parse_sweep",
    "section_key",
    "sweep_names",
    "sweep_path",
    "trial_key",
]

SWEEPS = ShippedFiles("hil.sweep", "examples", "sweep")
DISTRIBUTIONS = ("normal", "uniform", "lognormal")
_RANGES = ("linspace", "geomspace")
_RESERVED = {
    "name": "the runner names each point's trial",
    "seed": "give the seeds with the sweep's top-level seed key",
    "output": "the runner names each point's recording",
    "plant_overrides": "give plant overrides as plant.KEY",
}
_CHOICES = "{normal = [mean, sigma]}, {uniform = [low, high]}, {lognormal = [mu, sigma]}"
_KEY = re.compile(r"[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*")
_SEED_MAX = 2**32 - 1
MAX_POINTS = 1_000_000
"""The most points a sweep may have."""


@dataclass(frozen=True)
class Axis:
    """One grid axis: a dotted trial key and its values, in order."""

    key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Draw:
    """One random key: ``distribution`` (one of :data:`DISTRIBUTIONS`) with its two
    parameters (normal: mean, standard deviation; uniform: low, high; lognormal: mu, sigma of
    the underlying normal)."""

    key: str
    distribution: str
    params: tuple[float, float]

    def sample(self, rng: np.random.Generator) -> float:
        """One value drawn with ``rng``."""
        a, b = self.params
        if self.distribution == "normal":
            return float(rng.normal(a, b))
        if self.distribution == "uniform":
            return float(rng.uniform(a, b))
        return float(rng.lognormal(a, b))


@dataclass(frozen=True)
class Sweep:
    """A sweep file, checked; the base trial read and checked too.

    :param source: the sweep file's path (errors name it).
    :param text: the sweep file as written.
    :param base: the base trial as the file names it.
    :param base_source: the base trial's file.
    :param base_data: the base trial's parsed TOML (never modified).
    :param base_text: the base trial file as written.
    :param base_spec: the base trial, parsed.
    :param seeds: the seeds, in order (innermost axis of the points).
    :param draw_seed: seeds the random draws with each point's seed.
    :param grid: the grid axes in file order.
    :param random: the random keys in file order.
    """

    name: str
    description: str
    source: str
    text: str
    base: str
    base_source: str
    base_data: Mapping[str, Any]
    base_text: str
    base_spec: TrialSpec
    seeds: tuple[int, ...]
    draw_seed: int
    grid: tuple[Axis, ...]
    random: tuple[Draw, ...]

    def swept_keys(self) -> list[str]:
        """The swept keys, the order of a point's values: the grid's, ``seed``, the random."""
        return [a.key for a in self.grid] + ["seed"] + [d.key for d in self.random]

    def size(self) -> int:
        """The number of points."""
        return math.prod(len(a.values) for a in self.grid) * len(self.seeds)


def section_key(section: str, key: str) -> str:
    """How errors name a sweep key: ``grid."compensator.gms.attraction"``, ``grid.duration``."""
    return f'{section}."{key}"' if "." in key else f"{section}.{key}"


def trial_key(key: str) -> str:
    """The dotted key a sweep key sets in the trial: ``plant.X`` -> ``plant_overrides.X``."""
    return "plant_overrides." + key[len("plant.") :] if key.startswith("plant.") else key


def sweep_names() -> list[str]:
    """The example sweeps shipped with the bench."""
    return SWEEPS.names()


def sweep_path(name: str) -> Path:
    """A shipped sweep by name, or a sweep file by path (ending in ``.toml``)."""
    return SWEEPS.path(name)


def load_sweep(name: str) -> Sweep:
    """Read and check a sweep (shipped name or file path) and its base trial."""
    path = sweep_path(name)
    data = read_toml(path)
    return parse_sweep(data, str(path), _text(path))


def _text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(str(path), "-", f"cannot be read as UTF-8 text ({err})") from err


def parse_sweep(data: Mapping[str, Any], source: str, text: str = "") -> Sweep:
    """Build a :class:`Sweep` from parsed TOML ``data``; ``source`` names the file (a relative
    base trial path is taken from its folder)."""
    root = Table(data, source)
    name = root.string("name", Path(source).stem)
    description = root.string("description", "")
    base = root.string("base")
    base_path = _base_path(base, source)
    base_data = read_toml(base_path)
    base_spec = parse_trial(base_data, str(base_path), _text(base_path))
    seeds = _seeds(root, source, base_spec.seed)
    draw_seed = root.integer("draw_seed", 0, at_least=0, at_most=2**63 - 1)
    grid = _grid(root.table("grid", required=False), source)
    random = _random(root.table("random", required=False), source)
    root.finish()
    _check_keys([a.key for a in grid], [d.key for d in random], source)
    size = math.prod(len(a.values) for a in grid) * len(seeds)
    if size > MAX_POINTS:
        raise ConfigError(source, "grid", f"at most {MAX_POINTS} points, got {size}")
    return Sweep(
        name=name, description=description, source=source, text=text, base=base,
        base_source=str(base_path), base_data=base_data, base_text=base_spec.text,
        base_spec=base_spec, seeds=seeds, draw_seed=draw_seed, grid=grid, random=random,
    )  # fmt: skip


def _base_path(base: str, source: str) -> Path:
    if base.endswith(".toml"):
        path = Path(base) if Path(base).is_absolute() else Path(source).parent / base
        if not path.is_file():
            raise ConfigError(source, "base", f"a trial file: {path} is not there")
        return path
    try:
        return trial_path(base)
    except ConfigError as err:
        raise ConfigError(source, "base", err.expected) from err


def _seeds(root: Table, source: str, default: int) -> tuple[int, ...]:
    if not root.has("seed"):
        return (default,)
    value = root.raw("seed")
    if isinstance(value, Mapping):
        table = Table(value, source, "seed")
        pair = table.raw("range") if table.has("range") else None
        table.finish()
        if not isinstance(pair, list) or len(pair) != 2:
            raise table.error("range", f"[first, last] (both included), got {pair!r}")
        first, last = (_seed(source, f"seed.range[{i}]", v) for i, v in enumerate(pair))
        if not first <= last < first + MAX_POINTS:
            raise table.error(
                "range", f"[first, last] with first <= last, at most {MAX_POINTS}, got {pair!r}"
            )
        return tuple(range(first, last + 1))
    if isinstance(value, list):
        if not value:
            raise root.error("seed", "at least one seed")
        seeds = tuple(_seed(source, f"seed[{i}]", v) for i, v in enumerate(value))
        _unique(source, "seed", seeds)
        return seeds
    return (_seed(source, "seed", value),)


def _seed(source: str, key: str, value: Any) -> int:
    return check_integer(source, key, value, at_least=0, at_most=_SEED_MAX, strict=True)


def _unique(source: str, key: str, values: Sequence[Any]) -> None:
    seen: set[str] = set()
    for value in values:
        encoded = json.dumps(value, sort_keys=True, default=str)
        if encoded in seen:
            raise ConfigError(source, key, f"distinct values, {value!r} is given twice")
        seen.add(encoded)


def _flat(
    table: Table | None, is_leaf: Callable[[Mapping[str, Any]], bool], prefix: str = ""
) -> list[tuple[str, Any]]:
    """The keys of ``table`` as dotted keys, unquoted dotted keys (nested tables) flattened;
    ``is_leaf(value)`` says where a value starts."""
    if table is None:
        return []
    found: list[tuple[str, Any]] = []
    for name in table.names():
        value = table.raw(name)
        key = f"{prefix}.{name}" if prefix else name
        if isinstance(value, Mapping) and not is_leaf(value):
            found += _flat(Table(value, ""), is_leaf, key)
        else:
            found.append((key, value))
    return found


def _is_range(value: Mapping[str, Any]) -> bool:
    """A grid value that is a table of one range is a leaf, any other table a dotted key."""
    return len(value) == 1 and next(iter(value)) in _RANGES


def _is_draw(value: Mapping[str, Any]) -> bool:
    """A random value that is a table of tables is a dotted key, any other table a leaf (a
    distribution, or a mistake to report there)."""
    return not value or not all(isinstance(v, Mapping) for v in value.values())


def _grid(table: Table | None, source: str) -> tuple[Axis, ...]:
    axes = []
    for key, value in _flat(table, _is_range):
        where = section_key("grid", key)
        if isinstance(value, Mapping):
            values = _range(source, where, *next(iter(value.items())))
        elif isinstance(value, list) and value:
            values = tuple(value)
        else:
            raise ConfigError(
                source, where, f"a list of values, {{linspace = [start, stop, count]}} or "
                f"{{geomspace = [start, stop, count]}}, got {value!r}",
            )  # fmt: skip
        _unique(source, where, values)
        axes.append(Axis(key, values))
    return tuple(axes)


def _range(source: str, where: str, kind: str, value: Any) -> tuple[float, ...]:
    key = f"{where}.{kind}"
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(source, key, f"[start, stop, count], got {value!r}")
    positive = 0.0 if kind == "geomspace" else None
    start, stop = (
        check_number(source, f"{key}[{i}]", v, above=positive) for i, v in enumerate(value[:2])
    )
    count = check_integer(source, f"{key}[2]", value[2], at_least=1, strict=True)
    spaced = np.geomspace if kind == "geomspace" else np.linspace
    return tuple(float(v) for v in spaced(start, stop, count))


def _random(table: Table | None, source: str) -> tuple[Draw, ...]:
    draws = []
    for key, value in _flat(table, _is_draw):
        where = section_key("random", key)
        if not (
            isinstance(value, Mapping) and len(value) == 1 and next(iter(value)) in DISTRIBUTIONS
        ):
            raise ConfigError(source, where, f"one of {_CHOICES}, got {value!r}")
        ((kind, params),) = value.items()
        spec = Table(value, source, where)
        a, b = spec.numbers(kind, length=2)
        if kind in ("normal", "lognormal") and not b >= 0.0:
            raise spec.error(kind, f"[{'mean' if kind == 'normal' else 'mu'}, sigma] with "
                             f"sigma >= 0, got {params!r}")  # fmt: skip
        if kind == "uniform" and not a < b:
            raise spec.error(kind, f"[low, high] with low < high, got {params!r}")
        draws.append(Draw(key, kind, (a, b)))
    return tuple(draws)


def _check_keys(grid: Sequence[str], random: Sequence[str], source: str) -> None:
    """Refuse malformed, reserved, repeated and overlapping keys (one inside another)."""
    seen: dict[str, str] = {}
    for section, key in [("grid", k) for k in grid] + [("random", k) for k in random]:
        where = section_key(section, key)
        if not _KEY.fullmatch(key):
            raise ConfigError(source, where, "a dotted key of bare TOML names (a-z, 0-9, _, -)")
        reason = _RESERVED.get(key.split(".")[0])
        if reason and not (key == "plant" or key.startswith("plant.")):
            raise ConfigError(source, where, f"cannot be swept: {reason}")
        target = trial_key(key)
        for other, other_where in seen.items():
            if target == other or target.startswith(other + ".") or other.startswith(target + "."):
                raise ConfigError(source, where, f"overlaps {other_where}")
        seen[target] = where
