"""A trial checked before anything starts: what :func:`hil.trial.prepare.prepare_trial` builds
from the trial's tables is built and dropped, errors keyed by the trial's dotted key."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hil.compensation import build_compensator
from hil.control.dob import DisturbanceObserver
from hil.control.excitation import build_excitation
from hil.control.factory import build_controller
from hil.reference.factory import build_reference
from hil.trial.plan import check_stand_in, compensator_parameters, plan_trial
from hil.trial.spec import TrialSpec, check_plant
from kernel.errors import ConfigError

__all__ = ["check_trial"]


def check_trial(spec: TrialSpec) -> None:
    """Build what :func:`hil.trial.prepare.prepare_trial` builds from the trial's tables (plant
    name, the keys of the plant overrides, reference, controller, compensator, disturbance
    observer) and drop it: nothing started, no bus, no output file.

    :raises ConfigError: keyed by the trial's dotted key (``reference.peak_velocity``, not the
        factory's ``peak_velocity``).
    """
    with _keyed("plant"):
        check_plant(spec)
    if spec.plant_overrides and spec.bus is None:
        from drive_emulator.presets import check_override_keys

        check_override_keys(spec.plant, spec.plant_overrides)  # their values: in the row
    if spec.axes:
        check_stand_in(spec)
    base_dir = Path(spec.source).parent if spec.source.endswith(".toml") else None
    with _keyed("reference"):
        reference = build_reference(spec.reference_kind, spec.reference, spec.source, base_dir)
    with _keyed("plant"):
        h = 1.0 / plan_trial(spec, reference, Path("unused.mcap")).rate
    with _keyed("controller"):
        build_controller(spec.controller_kind, spec.controller, h, spec.source)
    with _keyed("compensator"):
        params, source = compensator_parameters(spec)
        build_compensator(spec.compensator_kind, params, source, h)
    if spec.excitation_kind != "none":
        with _keyed("excitation"):
            build_excitation(spec.excitation_kind, spec.excitation, spec.source)
    dob = spec.dob
    mass = dob.mass if dob is not None and dob.mass is not None else spec.feedforward_mass
    if dob is not None and mass > 0.0:
        with _keyed("dob"):
            DisturbanceObserver(dob.bandwidth, h, mass, dob.viscous, dob.limit or math.inf)


@contextmanager
def _keyed(table: str) -> Iterator[None]:
    """Re-raise a factory's ConfigError keyed within ``table`` by the trial's dotted key."""
    try:
        yield
    except ConfigError as err:
        key = err.key
        if table == "plant":
            key = "rate" if key == "rate" else "plant"
        elif key in ("", "-"):
            key = table
        elif key != table and not key.startswith(table + "."):
            key = f"{table}.{key}"
        raise ConfigError(err.source, key, err.expected) from err
