"""Build a reference from a kind and a parameter table (e.g. a trial file's ``[reference]``).

kind       required keys                               optional keys (default)
=========  ==========================================  ==========================================
reversal   (none)                                      peak_velocity (0.1 m/s), acceleration
                                                       (0.1 m/s^2), stroke (0.2 m), cycles (2),
                                                       top (0 m): 002's reference
sine       amplitude [m], peak_velocity [m/s], and     offset (0 m)
           exactly one of cycles, duration [s]
csv        path (str; relative to ``base_dir``)        ends ("clamped" or "natural")
stops      peak_velocity [m/s], acceleration [m/s^2]   direction ("positive": P2P stops, or
                                                       "negative": N2N), cruise [s] (a 10 mm
                                                       run), dwell (0 s), stops (1), offset (0 m),
                                                       shape ("raised-cosine" or "constant")
irregular  duration [s], peak_velocity [m/s],          seed (0), min_hold (0.05 s), max_hold
           acceleration [m/s^2]                        (0.5 s), offset (0 m)
constant-  velocities [m/s] (each > 0), stroke [low,   acceleration (2 m/s^2), settle_time
velocity   high] m                                     (0.25 s), settle_distance (1e-3 m),
                                                       measure_time (0.5 s), measure_distance
                                                       (3e-4 m), map_velocity (0: none), offset
                                                       (0 m): 002 5.1's runs
positions  positions [m], rest [s]                     velocity (0.02 m/s), acceleration
                                                       (0.5 m/s^2), offset (0 m): rests at
                                                       the positions, joined by runs
=========  ==========================================  ==========================================
=======
The kinds and their keys are listed in :data:`hil.kinds.REFERENCES` (and by ``hil presets``).

Keys that have a value in the source documents are optional; the others are required. Unknown
keys, missing keys, wrong types and out-of-range values raise :class:`~kernel.errors.ConfigError`
with ``source`` (the trial file), the key and the allowed range. Errors inside a CSV file name
the CSV file and its row instead.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path

from hil.kinds import REFERENCES, kind_names
from hil.reference.base import Reference
from hil.reference.circle import CirclePath
from hil.reference.constant_velocity import RunsReference, position_holds, velocity_sweep
from hil.reference.csv_reference import ENDS, CsvReference
from hil.reference.irregular import IrregularReference
from hil.reference.reversal import ReversalTrajectory
from hil.reference.sine import SineReference
from hil.reference.stops import DIRECTIONS, StopsReference
from kernel.errors import ConfigError
from kernel.params import check_integer, check_keys, check_number, with_source

KINDS = kind_names(REFERENCES)

_OWNERS = (
    "ReversalTrajectory",
    "SineReference",
    "CsvReference",
    "StopsReference",
    "IrregularReference",
    "CirclePath",
    "RunsReference",
)
"""The constructors whose errors are re-raised with the trial file as the source."""


def _number(source: str, params: Mapping[str, object], key: str) -> float:
    # type check only; the constructors check the ranges
    return check_number(source, key, params[key], "", allow_inf=True)


def build_reference(
    kind: str,
    params: Mapping[str, object],
    source: str,
    base_dir: str | os.PathLike[str] | None = None,
) -> Reference:
    """The reference of ``kind`` (one of :data:`KINDS`) with ``params``.

    :param source: where ``params`` came from (a file name), used in error messages.
    :param base_dir: directory against which a relative CSV ``path`` is resolved (usually the
        trial file's directory); None keeps it relative to the working directory.
    """
    try:
        if kind == "reversal":
            keys = ("peak_velocity", "acceleration", "stroke", "cycles", "top")
            check_keys(source, kind, params, (), keys)
            values = {k: _number(source, params, k) for k in keys if k in params}
            cycles = check_integer(source, "cycles", params.get("cycles", 2), at_least=1)
            return ReversalTrajectory(
                peak_velocity=values.get("peak_velocity", 0.1),
                acceleration=values.get("acceleration", 0.1),
                stroke=values.get("stroke", 0.2),
                cycles=cycles,
                top=values.get("top", 0.0),
            )
        if kind == "sine":
            check_keys(
                source,
                kind,
                params,
                ("amplitude", "peak_velocity"),
                ("cycles", "duration", "offset"),
            )
            if ("cycles" in params) == ("duration" in params):
                raise ConfigError(
                    source, "cycles", "exactly one of 'cycles' and 'duration' for 'sine'"
                )
            values = {k: _number(source, params, k) for k in params}
            return SineReference(
                amplitude=values["amplitude"],
                peak_velocity=values["peak_velocity"],
                cycles=values.get("cycles"),
                duration=values.get("duration"),
                offset=values.get("offset", 0.0),
            )
        if kind == "csv":
            check_keys(source, kind, params, ("path",), ("ends",))
            raw_path = params["path"]
            if not isinstance(raw_path, str) or not raw_path:
                raise ConfigError(source, "path", f"a CSV file name (a string), got {raw_path!r}")
            ends = params.get("ends", "clamped")
            if ends == "clamped" or ends == "natural":
                path = Path(raw_path)
                if base_dir is not None and not path.is_absolute():
                    path = Path(base_dir) / path
                return CsvReference(path, ends=ends)
            raise ConfigError(source, "ends", f"one of {', '.join(ENDS)}, got {ends!r}")
        if kind == "circle":
            return _circle(params, source).axis(0)
        if kind == "stops":
            return _stops(params, source)
        if kind == "irregular":
            return _irregular(params, source)
        if kind == "constant-velocity":
            return _constant_velocity(params, source)
        if kind == "positions":
            return _positions(params, source)
    except ConfigError as err:
        if err.source in _OWNERS:
            raise with_source(err, source) from err
        raise
    raise ConfigError(source, "kind", f"one of {', '.join(KINDS)}, got {kind!r}")


def _circle(params: Mapping[str, object], source: str) -> CirclePath:
    """001's circle; the trial's first axis is X (its reference is the factory's result), the
    second Y (:meth:`CirclePath.axis`)."""
    keys = ("radius", "feed", "revolutions", "start_angle_deg", "ramp")
    check_keys(source, "circle", params, keys[:2], keys[2:])
    values = {k: _number(source, params, k) for k in keys if k in params}
    return CirclePath(
        radius=values["radius"],
        feed=values["feed"],
        revolutions=values.get("revolutions", 1.0),
        start_angle=math.radians(values.get("start_angle_deg", 0.0)),
        ramp=values.get("ramp", 0.0),
    )


def _stops(params: Mapping[str, object], source: str) -> StopsReference:
    numbers = ("peak_velocity", "acceleration", "cruise", "dwell", "offset")
    optional = ("cruise", "dwell", "offset", "direction", "stops", "shape")
    check_keys(source, "stops", params, numbers[:2], optional)
    values = {k: _number(source, params, k) for k in numbers if k in params}
    direction = params.get("direction", "positive")
    if direction != "positive" and direction != "negative":
        raise ConfigError(source, "direction", f"one of {', '.join(DIRECTIONS)}, got {direction!r}")
    return StopsReference(
        peak_velocity=values["peak_velocity"],
        acceleration=values["acceleration"],
        direction=direction,
        cruise=values.get("cruise"),
        dwell=values.get("dwell", 0.0),
        stops=check_integer(source, "stops", params.get("stops", 1), at_least=1),
        offset=values.get("offset", 0.0),
        shape=str(params.get("shape", "raised-cosine")),
    )


def _irregular(params: Mapping[str, object], source: str) -> IrregularReference:
    numbers = ("duration", "peak_velocity", "acceleration", "min_hold", "max_hold", "offset")
    check_keys(source, "irregular", params, numbers[:3], (*numbers[3:], "seed"))
    values = {k: _number(source, params, k) for k in numbers if k in params}
    return IrregularReference(
        duration=values["duration"],
        peak_velocity=values["peak_velocity"],
        acceleration=values["acceleration"],
        seed=check_integer(source, "seed", params.get("seed", 0), at_least=0),
        min_hold=values.get("min_hold", 0.05),
        max_hold=values.get("max_hold", 0.5),
        offset=values.get("offset", 0.0),
    )


def _numbers(source: str, params: Mapping[str, object], key: str) -> list[float]:
    raw = params[key]
    if not isinstance(raw, list | tuple) or not raw:
        raise ConfigError(source, key, f"a non-empty list of numbers, got {raw!r}")
    return [check_number(source, key, v, "") for v in raw]


def _constant_velocity(params: Mapping[str, object], source: str) -> RunsReference:
    numbers = (
        "acceleration", "settle_time", "settle_distance", "measure_time", "measure_distance",
        "map_velocity", "offset",
    )  # fmt: skip
    check_keys(source, "constant-velocity", params, ("velocities", "stroke"), numbers)
    values = {k: _number(source, params, k) for k in numbers if k in params}
    stroke = _numbers(source, params, "stroke")
    if len(stroke) != 2 or not stroke[0] < stroke[1]:
        raise ConfigError(source, "stroke", f"[low, high] in m with low < high, got {stroke}")
    acceleration = values.get("acceleration", 2.0)
    settle = (values.get("settle_time", 0.25), values.get("settle_distance", 1e-3))
    runs = velocity_sweep(
        _numbers(source, params, "velocities"), (stroke[0], stroke[1]),
        start=values.get("offset", 0.0), acceleration=acceleration,
        settle_time_s=settle[0], settle_distance=settle[1],
        measure_time=values.get("measure_time", 0.5),
        measure_distance=values.get("measure_distance", 3e-4),
        map_velocity=values.get("map_velocity", 0.0),
    )  # fmt: skip
    return RunsReference(runs, acceleration, values.get("offset", 0.0), *settle)


def _positions(params: Mapping[str, object], source: str) -> RunsReference:
    numbers = ("rest", "velocity", "acceleration", "offset")
    check_keys(source, "positions", params, ("positions", "rest"), numbers[1:])
    values = {k: _number(source, params, k) for k in numbers if k in params}
    velocity = check_number(source, "velocity", values.get("velocity", 0.02), "m/s", above=0.0)
    acceleration = check_number(
        source, "acceleration", values.get("acceleration", 0.5), "m/s^2", above=0.0
    )
    runs, _ = position_holds(
        _numbers(source, params, "positions"),
        check_number(source, "rest", values["rest"], "s", above=0.0),
        start=values.get("offset", 0.0), velocity=velocity, acceleration=acceleration,
    )  # fmt: skip
    return RunsReference(runs, acceleration, values.get("offset", 0.0))
