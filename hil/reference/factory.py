"""Build a reference from a kind and a parameter table (e.g. a trial file's ``[reference]``).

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
