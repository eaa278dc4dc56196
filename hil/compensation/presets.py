"""Compensator parameters identified for a plant, shipped with the bench.

``hil/compensation/presets/PLANT.toml`` holds, per compensator kind, the parameters 002 (and
000) identified on that machine; a trial whose ``[compensator]`` table names only the kind
(or ``hil run --compensator KIND``) takes them from there. A ``curve`` table (the asymmetric
Stribeck curve) is given to every kind that reads ``positive`` / ``negative``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hil.compensation.factory import COMPENSATORS
from kernel.errors import ConfigError
from kernel.tables import ShippedFiles, Table, read_toml

COMPENSATOR_PRESETS = ShippedFiles("hil.compensation", "presets", "compensator preset")
_CURVE_KINDS = ("static", "classic", "arctan", "one-sided-arctan", "lugre", "gms",
                "gms-directional", "static+gms")  # fmt: skip


def identified_parameters(plant: str, kind: str, source: str) -> dict[str, Any]:
    """The shipped ``[compensator]`` parameters of ``kind`` for ``plant`` (empty for none,
    and for an unknown kind, which the factory then reports). They are what was identified on
    the machine, read from these files, never from the emulated plant's preset: a trial's
    plant overrides do not reach the compensator.

    :raises ConfigError: naming ``source`` (the trial) when the plant has no such parameters.
    """
    if kind == "none" or kind not in COMPENSATORS:
        return {}
    missing = ConfigError(
        source, "compensator",
        f"parameters for a {kind} compensator: none are shipped for plant {plant!r} "
        f"(hil/compensation/presets); give them in the [compensator] table",
    )  # fmt: skip
    if plant not in COMPENSATOR_PRESETS.names():
        raise missing
    path = COMPENSATOR_PRESETS.path(plant)
    params = parameters_in(path, kind, plant=plant)
    if params is None:
        raise missing
    return params


def parameters_in(path: Path, kind: str, *, plant: str | None = None) -> dict[str, Any] | None:
    """The ``[compensator]`` parameters of ``kind`` in the compensator-preset file ``path``
    (``plant``, ``[curve]``, ``[kinds.KIND]``: the shipped presets' format, also what ``hil
    identify --out`` writes); None when the file has no ``[kinds.KIND]``. ``plant``, when
    given, must be the file's.

    :raises ConfigError: naming the file and the key (a file that is not there, bad TOML, a
        missing ``plant`` or ``kinds``).
    """
    if kind == "none" or kind not in COMPENSATORS:
        return {}
    root = Table(read_toml(path), str(path))
    root.string("plant", choices=(plant,) if plant is not None else None)
    kinds = root.table("kinds")
    assert kinds is not None
    curve = root.table("curve", required=False)
    if not kinds.has(kind):
        return None
    params = dict(kinds.raw(kind))
    if kind in _CURVE_KINDS and curve is not None:
        for side in ("positive", "negative"):
            if curve.has(side) and side not in params:
                params[side] = curve.raw(side)
    return params


def preset_source(plant: str) -> str:
    """The file the identified parameters of ``plant`` come from (for error messages)."""
    return str(COMPENSATOR_PRESETS.path(plant)) if plant in COMPENSATOR_PRESETS.names() else plant
