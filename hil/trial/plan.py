"""What a trial resolves to before anything is built: its cycle plan (rate, cycles, output
file) and where its compensator's parameters come from. Light to import (no bus, recorder or
link), so that :mod:`hil.trial.check` checks a trial at once."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.compensation.presets import (
    identified_parameters,
    parameter_file_plant,
    parameters_in,
    preset_source,
)
from hil.reference.base import Reference
from hil.trial.spec import TrialSpec
from kernel.errors import ConfigError

__all__ = [
    "TrialPlan",
    "check_stand_in",
    "compensator_parameters",
    "default_output",
    "first_axis",
    "plan_trial",
]


@dataclass(frozen=True)
class TrialPlan:
    """What a trial resolves to before anything starts: rate [Hz], cycles, output file."""

    rate: float
    cycles: int
    output: Path


def default_output(spec: TrialSpec, folder: Path = Path("recordings")) -> Path:
    """``recordings/NAME-YYYYmmdd-HHMMSS.mcap``."""
    return folder / f"{spec.name}-{time.strftime('%Y%m%d-%H%M%S')}.mcap"


def _plant_rate(spec: TrialSpec) -> float:
    """The trial's rate, else the emulated plant's (the untouched preset: overrides change
    axis tables, never the cycle rate)."""
    if spec.rate is not None:
        return spec.rate
    if spec.bus is not None:
        raise ConfigError(spec.source, "rate", "a cycle rate in Hz for a drive on a given bus")
    from drive_emulator.presets import load_preset  # the emulated plant's own rate

    return load_preset(spec.plant).axis(spec.axis or first_axis(spec)).cycle_rate


def first_axis(spec: TrialSpec) -> str | None:
    """The first ``[axes.NAME]`` of a multi-axis trial (None for one axis)."""
    return spec.axes[0].name if spec.axes else None


def plan_trial(spec: TrialSpec, reference: Reference, output: Path | None) -> TrialPlan:
    """The cycle rate (the trial's, else the emulated plant's), the cycles of the duration (the
    trial's, else the reference's) and the output file (given, the trial's, else dated)."""
    rate = _plant_rate(spec)
    duration = spec.duration if spec.duration is not None else reference.duration
    cycles = max(1, round(duration * rate))
    return TrialPlan(rate, cycles, output or spec.output or default_output(spec))


def compensator_parameters(spec: TrialSpec) -> tuple[dict[str, Any], str]:
    """The trial's compensator parameters and the file they come from: a ``parameters`` file
    (``[compensator] parameters`` or ``hil run --parameters``), the ``[compensator]`` table,
    or, for a table with only the kind, those identified for the plant (``hil/compensation/
    presets``). Never from the plant preset: the plant overrides stay unseen by the
    compensator.

    :raises ConfigError: naming the parameter file, when it has no table of the kind.
    """
    if spec.compensator_parameters is not None:
        path = spec.compensator_parameters
        found = parameters_in(path, spec.compensator_kind)
        plant = parameter_file_plant(path)
        if found is not None and plant != spec.plant:  # allowed: e.g. 002's on a worn plant
            warnings.warn(
                f"{path}: parameters identified on plant {plant!r}, the trial's plant is "
                f"{spec.plant!r}",
                stacklevel=2,
            )
        if found is None:
            raise ConfigError(
                str(path), "kinds", f"a [kinds.{spec.compensator_kind}] table for the trial's "
                f"{spec.compensator_kind} compensator",
            )  # fmt: skip
        return found, str(path)
    if spec.compensator:
        return dict(spec.compensator), spec.source
    params = identified_parameters(spec.plant, spec.compensator_kind, spec.source)
    return params, preset_source(spec.plant) if params else spec.source


def check_stand_in(spec: TrialSpec) -> None:
    """A multi-axis trial's top-level controller and compensator stand for its first axis
    (:func:`hil.trial.spec.parse_trial`) and it has no disturbance observer; one set after
    parsing (``hil run --controller``, ``--compensator``, ``--parameters``, ``--dob``) would
    apply to no axis: refuse it.

    :raises ConfigError: naming the key.
    """
    first, n = spec.axes[0], len(spec.axes)
    if (spec.controller_kind, spec.controller) != (first.controller_kind, first.controller):
        raise ConfigError(
            spec.source, "controller", f"one per axis, in its [axes.NAME] table ({n} axes)"
        )
    stand_in = (first.compensator_kind, first.compensator, None)
    if (spec.compensator_kind, spec.compensator, spec.compensator_parameters) != stand_in:
        raise ConfigError(
            spec.source, "compensator", f"one per axis, in its [axes.NAME] table ({n} axes)"
        )
    if spec.dob is not None:
        raise ConfigError(spec.source, "dob", f"no disturbance observer with {n} axes")
