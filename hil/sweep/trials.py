"""A sweep's points as trials: the point's values set into the base trial, checked as a trial
file is, errors named by the sweep file and key.

:func:`point_trial` sets each swept key into a copy of the base trial's TOML and parses it
with :func:`hil.trial.spec.parse_trial`; :func:`check_sweep` does so for every point and also
builds each point's reference, controller, compensator and disturbance observer (as
:func:`hil.trial.prepare.prepare_trial` will), so that a misspelt key or a bad grid value fails
at once, in one line naming the sweep file and the key (``grid."compensator.gms.attraction"``).
A random draw that a point's trial refuses (out of range) is that point's error, reported in
its row, unless every point refuses its draws (then the key is wrong: a sweep error). What only
the runner finds (the plant's own checks of an override, a fault while running) is the point's
error too, recorded in its row: the sweep goes on.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hil.compensation.presets import identified_parameters
from hil.sweep.points import Point, sweep_points
from hil.sweep.spec import Sweep, section_key, trial_key
from hil.trial.check import check_trial
from hil.trial.spec import TrialSpec, parse_trial
from kernel.errors import ConfigError

__all__ = ["PointTrial", "check_sweep", "point_data", "point_text", "point_trial"]


@dataclass(frozen=True)
class PointTrial:
    """A point and its trial, or why the trial was refused (one line; ``spec`` is None)."""

    point: Point
    spec: TrialSpec | None
    error: str = ""


def point_data(sweep: Sweep, point: Point) -> dict[str, Any]:
    """The base trial's TOML with the point's values set: named ``SWEEP@INDEX``, the point's
    seed, no ``output`` (the runner names recordings). When a swept key is in
    ``[compensator]`` and the base's table gives only the kind, the table is first filled with
    the parameters identified for the plant, so that the other parameters keep their values.

    :raises ConfigError: naming the base trial and the trial key (:func:`point_trial` names
        the sweep instead).
    """
    data = copy.deepcopy(dict(sweep.base_data))
    data.pop("output", None)
    data["name"] = f"{sweep.name}@{point.index}"
    _fill_compensator(data, sweep, point)
    if any(k.startswith("plant.") for k in point.values):
        _flatten_overrides(data)
    for key, value in point.values.items():
        _set(data, key, copy.deepcopy(value), sweep.base_source)
    return data


def _fill_compensator(data: dict[str, Any], sweep: Sweep, point: Point) -> None:
    table = data.get("compensator")
    swept = [k for k in point.values if k.startswith("compensator.") and k != "compensator.kind"]
    if not swept or not isinstance(table, dict) or set(table) != {"kind"}:
        return
    kind = point.values.get("compensator.kind", table["kind"])
    plant = point.values.get("plant", data.get("plant"))
    if isinstance(kind, str) and isinstance(plant, str):
        params = identified_parameters(plant, kind, sweep.base_source)
        data["compensator"] = {"kind": table["kind"], **copy.deepcopy(params)}


def _flatten_overrides(data: dict[str, Any]) -> None:
    """The base's ``[plant_overrides]`` as one dotted key per value (TOML nests
    ``friction.coulomb_scale = 1.1`` into tables), so that a swept ``plant.X`` replaces the
    base's X instead of giving it twice."""
    table = data.get("plant_overrides")
    if not isinstance(table, dict):
        return
    flat: dict[str, Any] = {}

    def walk(node: dict[str, Any], prefix: str) -> None:
        for name, value in node.items():
            key = f"{prefix}{name}"
            if isinstance(value, dict):
                walk(value, f"{key}.")
            else:
                flat[key] = value

    walk(table, "")
    data["plant_overrides"] = flat


def _set(data: dict[str, Any], key: str, value: Any, source: str) -> None:
    """Set sweep ``key`` in the trial ``data`` (``plant.X``: one dotted key of
    ``[plant_overrides]``), creating intermediate tables."""
    plant = key.startswith("plant.")
    path = ["plant_overrides", key[len("plant.") :]] if plant else key.split(".")
    table = data
    for depth, name in enumerate(path[:-1]):
        table = table.setdefault(name, {})
        if not isinstance(table, dict):
            where = ".".join(path[: depth + 1])
            raise ConfigError(source, where, f"a table (to set {trial_key(key)}), got {table!r}")
    table[path[-1]] = value


def point_text(sweep: Sweep, point: Point) -> str:
    """The trial's text for its recording: the base file, then a comment block with the
    sweep, the point and its values."""
    lines = [
        f"# hil sweep {sweep.name} ({sweep.source}): point {point.index}, key {point.key}",
        *(f"# {key} = {_toml(value)}" for key, value in point.values.items()),
    ]
    return sweep.base_text.rstrip("\n") + "\n\n" + "\n".join(lines) + "\n"


def _toml(value: Any) -> str:
    """A value written the TOML way (for a comment)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return str(value)


def point_trial(sweep: Sweep, point: Point) -> TrialSpec:
    """The point's trial, parsed as a trial file is.

    :raises ConfigError: naming the sweep file and the swept key that fails
        (``grid."reference.peak_velocity"``), or the trial's file and key when no swept key is
        involved (the sweep and the point are named then).
    """
    try:
        return _parsed(sweep, point)
    except ConfigError as err:
        raise _for_sweep(sweep, point, err)[1] from err


def _parsed(sweep: Sweep, point: Point) -> TrialSpec:
    return parse_trial(point_data(sweep, point), sweep.base_source, point_text(sweep, point))


def check_sweep(sweep: Sweep) -> list[PointTrial]:
    """Every point's trial, built and checked before anything runs (the base trial first).

    :raises ConfigError: for the base trial (naming its file), a grid key or value, or a
        random key every point refuses (naming the sweep file and the key).
    """
    check_trial(sweep.base_spec)
    checked: list[PointTrial] = []
    refused: dict[str, list[ConfigError]] = {}
    seen: set[str] = set()  # the values (the seed aside) of points already checked
    for point in sweep_points(sweep):
        try:
            spec = _parsed(sweep, point)
            values = {k: v for k, v in point.values.items() if k != "seed"}
            same = json.dumps(values, sort_keys=True, default=str)
            if same not in seen:  # the seed changes nothing check_trial looks at
                check_trial(spec)
                seen.add(same)
        except ConfigError as err:
            section, mapped = _for_sweep(sweep, point, err)
            if section != "random":
                raise mapped from err
            refused.setdefault(mapped.key, []).append(mapped)
            checked.append(PointTrial(point, None, str(mapped)))
        else:
            checked.append(PointTrial(point, spec))
    for errors in refused.values():
        if len(errors) == len(checked):
            raise errors[0]
    return checked


def _for_sweep(sweep: Sweep, point: Point, err: ConfigError) -> tuple[str | None, ConfigError]:
    """``err`` (keyed by the trial's dotted key) named by the swept key it comes from, with its
    section (``grid`` or ``random``); None and the error with the point added if none."""
    swept = {trial_key(a.key): ("grid", a.key) for a in sweep.grid}
    swept |= {trial_key(d.key): ("random", d.key) for d in sweep.random}
    failing = err.key.replace('"', "")
    matches = [
        k for k in swept
        if failing == k or failing.startswith((k + ".", k + "[")) or k.startswith(failing + ".")
    ]  # fmt: skip
    if not matches:
        where = f"sweep {sweep.source}, point {point.index}: {point.key}"
        return None, ConfigError(err.source, err.key, f"{err.expected} ({where})")
    section, key = swept[max(matches, key=len)]
    detail = err.expected if failing == trial_key(key) else f"{failing}: {err.expected}"
    return section, ConfigError(
        sweep.source, section_key(section, key), f"{detail} (point {point.index})"
    )
