"""A trial checked and built before anything starts: reference, controller, compensator, bus,
bus load, cycle plan, output file and the emulated plant's overrides. Every bad input fails
here, in one line, before a drive is started or a recording is opened.

The controller side takes nothing from the overridden plant: the cycle rate comes from the
untouched preset, the feedforward mass from the trial file, a compensator's parameters from the
trial file or the identified ones (``hil/compensation/presets``). The overrides only go to the
emulated drive (and into the recording); the plant is loaded with them here only to check
them."""

from __future__ import annotations

import json
import math
import platform
import socket
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, cast

import can

import hil
from hil.bus import BusConfig
from hil.compensation import Compensator, build_compensator
from hil.compensation.sinc import SincCompensator
from hil.control.base import FeedbackController
from hil.control.dob import DisturbanceObserver
from hil.control.excitation import Excitation, build_excitation
from hil.control.factory import build_controller
from hil.control.law import ControlLaw, ExtraTerm
from hil.control.open_loop import GatedController
from hil.control.ptc import PerfectTracking
from hil.control.rigid_body import RigidBody
from hil.control.supervisor import default_limits
from hil.link.description import DriveDescription, load_description
from hil.link.fixed_pdo import fixed_plan, mapping_is_fixed
from hil.link.pdo_plan import PLANS, PdoPlan, check_plans
from hil.recording.errors import RecordingExistsError
from hil.reference.base import Reference
from hil.reference.circle import CircleAxis
from hil.reference.factory import build_reference
from hil.reference.patterns import default_epsilon
from hil.trial.plan import (
    TrialPlan,
    check_stand_in,
    compensator_parameters,
    default_output,
    first_axis,
    plan_trial,
)
from hil.trial.spec import DobSpec, TrialSpec
from kernel.errors import ConfigError
from kernel.params import with_source

__all__ = [
    "PreparedTrial",
    "TrialPlan",
    "check_plant_overrides",
    "check_stand_in",
    "compensator_parameters",
    "default_output",
    "plan_trial",
    "prepare_trial",
    "recording_metadata",
]


def check_plant_overrides(spec: TrialSpec) -> None:
    """Load the emulated plant with the trial's overrides and build its axes, so that a bad
    override fails now, naming the trial file and ``plant_overrides.KEY``.

    :raises ConfigError: also for overrides on a real drive (``--real-drive``).
    """
    overrides = spec.plant_overrides
    if not overrides:
        return
    if spec.bus is not None:
        raise ConfigError(
            spec.source, "plant_overrides", "a real drive (a bus was given) has no emulated plant"
        )
    from drive_emulator.plant import LeadScrewAxis  # the plant models, as the drive builds them
    from drive_emulator.presets import load_preset

    preset = load_preset(spec.plant, overrides)
    for name, params in preset.axes.items():
        try:
            LeadScrewAxis(params, seed=spec.seed)
        except ConfigError as err:
            key = overrides.key(next(iter(overrides))) if len(overrides) == 1 else "plant_overrides"
            raise ConfigError(
                spec.source,
                key,
                f"({', '.join(overrides)}) leave plant {preset.name} axis {name} unfit to "
                f"emulate: '{err.key}': {err.expected}",
            ) from err


def resolved_spec(spec: TrialSpec) -> dict[str, Any]:
    """The trial as its recording's ``trial.resolved`` JSON object holds it (read back with
    :func:`hil.analysis.compare.resolved_trial`): every field but the file's text."""
    resolved = asdict(spec)
    resolved.pop("text")
    overrides = spec.plant_overrides
    resolved["plant_overrides"] = dict(overrides) if overrides is not None else None
    return cast(dict[str, Any], json.loads(json.dumps(resolved, default=str, sort_keys=True)))


def recording_metadata(
    spec: TrialSpec, plan: TrialPlan, engine: str = "bus"
) -> dict[str, dict[str, str]]:
    """The metadata records a trial's recording starts with: the trial (resolved, and the
    engine that ran it: ``bus`` or ``direct``), the plant (an emulated plant's preset text,
    untouched, and the overrides as JSON, ``{}`` for none), the software and the host."""
    overrides = spec.plant_overrides
    trial = {
        "name": spec.name,
        "source": spec.source,
        "resolved": json.dumps(resolved_spec(spec), default=str, sort_keys=True),
        "rate_hz": repr(plan.rate),
        "cycles": str(plan.cycles),
        "mode": spec.mode.value,
        "engine": engine,
        "seed": str(spec.seed),
        "pdo": spec.pdo,
    }
    plant = {
        "preset": spec.plant,
        "axis": spec.axis or "",
        "overrides": overrides.to_json() if overrides is not None else "{}",
    }
    if spec.bus is None:
        from drive_emulator.presets import preset_path

        plant["preset_toml"] = preset_path(spec.plant).read_text(encoding="utf-8")
    if spec.drive is not None:
        plant["drive_description"] = str(spec.drive)
        plant["drive_description_toml"] = spec.drive.read_text(encoding="utf-8")
    return {
        "trial": trial,
        "plant": plant,
        "software": {
            "hil": hil.__version__,
            "python": sys.version.split()[0],
            "python-can": can.__version__,
        },
        "host": {"name": socket.gethostname(), "platform": platform.platform()},
    }


@dataclass(frozen=True)
class PreparedTrial:
    """A trial checked and built, nothing started yet: every bad input fails before this."""

    spec: TrialSpec
    plan: TrialPlan
    reference: Reference
    law: ControlLaw
    pdo: PdoPlan
    bus: BusConfig
    emulated: bool
    force: bool
    axes: tuple[PreparedTrial, ...] = ()
    """A multi-axis trial's axes, each one axis' trial (its node id, reference and law), in
    node-id order; () for a one-axis trial (then :meth:`axis_trials` is the trial itself)."""
    description: DriveDescription | None = None
    """A real drive's description (``hil run --drive``): the link reads it."""

    def axis_trials(self) -> tuple[PreparedTrial, ...]:
        """The trial of each controlled axis, in the order of the cycle's drives."""
        return self.axes or (self,)


def _compensator(spec: TrialSpec, h: float) -> tuple[Compensator | None, TrialSpec]:
    """The trial's compensator (:func:`compensator_parameters`), and the trial with the
    parameters it got, so that the recording says which they were."""
    params, source = compensator_parameters(spec)
    compensator = build_compensator(spec.compensator_kind, params, source, h)
    return compensator, replace(spec, compensator=params)


def _excitation(spec: TrialSpec) -> Excitation | None:
    """The trial's identification excitation (``[excitation]``), or None. It is the cycle's
    only extra term, so that ``u_extra`` records exactly it: a DOB beside it is refused."""
    if spec.excitation_kind == "none":
        return None
    if spec.dob is not None:
        raise ConfigError(
            spec.source, "excitation",
            "no [dob] beside it (u_extra records the excitation alone)",
        )  # fmt: skip
    return build_excitation(spec.excitation_kind, spec.excitation, spec.source)


def _gated(controller: FeedbackController, excitation: Excitation | None) -> FeedbackController:
    """The controller, switched off in the excitation's open-loop windows."""
    if excitation is None or not excitation.open_windows:
        return controller
    return GatedController(controller, excitation.open_windows)


def _ptc(spec: TrialSpec, reference: Reference, h: float) -> PerfectTracking | None:
    """000's perfect tracking feedforward of the trial's nominal plant, if it asks for it."""
    if spec.feedforward_kind != "ptc":
        return None
    try:
        plant = RigidBody(spec.feedforward_mass, spec.feedforward_viscous)
        return PerfectTracking(reference, plant, h)
    except ConfigError as err:
        raise ConfigError(spec.source, f"feedforward.{err.key}", err.expected) from err


def _peak_force(spec: TrialSpec) -> float:
    """The emulated plant's peak force at the nut [N] (its amplifier's torque through the
    lead: what the drive's 0x6072 lets through); inf for a real drive (its link bounds it)."""
    if spec.bus is not None:
        return math.inf
    from drive_emulator.presets import load_preset

    axis = load_preset(spec.plant, spec.plant_overrides).axis(spec.axis or first_axis(spec))
    return axis.motor.max_torque * 2.0 * math.pi / axis.transmission.lead


def _preset_bounds(spec: TrialSpec) -> tuple[float, float, float]:
    """The emulated plant's peak force [N], moving mass [kg] and the fastest speed [m/s] its
    velocity feedback reports, all at the nut, from its untouched preset (the controller side
    does not see the overrides), read once: the amplifier's torque through the lead; every
    rotating inertia reflected through the lead (J (2 pi / p)^2) plus the load, as
    :mod:`drive_emulator.mechanics` reflects them; a tacho's ADC range (less its offset)
    through the lead, inf for a velocity from the encoder."""
    from drive_emulator.presets import load_preset

    axis = load_preset(spec.plant).axis(spec.axis or first_axis(spec))
    lead = axis.transmission.lead
    radius = lead / (2.0 * math.pi)
    inertia = axis.motor.rotor_inertia + axis.transmission.screw_inertia
    force, mass = axis.motor.max_torque / radius, inertia / radius**2 + axis.transmission.load_mass
    tacho = axis.tacho
    if axis.velocity_source != "tacho" or tacho is None:
        return force, mass, math.inf
    rad_per_s = (tacho.adc_range - abs(tacho.offset)) / tacho.gain
    return force, mass, rad_per_s * lead / (2.0 * math.pi)


REFERENCE_SAMPLES = 20_000
"""The most samples the reference's span and peak speed are taken from (one per cycle for a
trial shorter than that)."""


def _reference_bounds(reference: Reference, h: float) -> tuple[tuple[float, float], float]:
    """The span of the reference's positions (low, high) [m] and its peak speed [m/s], from a
    sample every cycle (every duration / 20 000 s for a longer one) and at its end."""
    duration = reference.duration
    count = max(1, min(REFERENCE_SAMPLES, math.ceil(duration / h)))
    samples = [reference.sample(duration * i / count) for i in range(count + 1)]
    positions = [s.position for s in samples]
    return (min(positions), max(positions)), max(abs(s.velocity) for s in samples)


def _resolved_limits(
    spec: TrialSpec, reference: Reference, h: float, description: DriveDescription | None,
    law: ControlLaw,
) -> TrialSpec:  # fmt: skip
    """The trial (one axis) with every key of its limits: the ``[limits]`` given, the others
    by :func:`~hil.control.supervisor.default_limits` of its plant (the preset, without the
    overrides the controller side does not see), its reference and its law's excitation (the
    travel it means with the feedback off). A drive on a bus has no
    plant here: its ``velocity`` and ``force_slew`` must be given, by the trial or by the
    drive's description (its ``[limits]``, the machine's).

    :raises ConfigError: naming ``limits.KEY``.
    """
    given = dict(spec.limits)
    span, peak_velocity = _reference_bounds(reference, h)
    measurable = math.inf
    if spec.bus is None:
        peak_force, mass, measurable = _preset_bounds(spec)
    else:
        if description is not None and spec.drive is not None:
            described = {"velocity": description.velocity_limit,
                         "force_slew": description.force_slew_limit}  # fmt: skip
            given = {k: v for k, v in described.items() if v is not None} | given
        missing = [k for k in ("velocity", "force_slew") if k not in given]
        if missing:
            raise ConfigError(
                spec.source, f"limits.{missing[0]}", "a value for a drive on a [bus] (in the "
                "trial, or in the drive description's [limits]): its plant is unknown here, "
                "so no default can be derived from it",
            )  # fmt: skip
        peak_force, mass = given["force_slew"] * h, 1.0  # velocity and slew given: unused
    travel = max([t.free_travel for t in law.extra_terms if isinstance(t, Excitation)],
                 default=0.0)  # fmt: skip
    defaults = default_limits(
        h=h, peak_force=peak_force, mass=mass, span=span, peak_velocity=peak_velocity,
        position_limits=spec.position_limits, measurable_velocity=measurable,
        free_travel=travel,
    )  # fmt: skip
    try:
        limits = replace(defaults, **given)
    except ConfigError as err:
        raise ConfigError(spec.source, f"limits.{err.key}", err.expected) from err
    return replace(spec, limits=asdict(limits))


def _extra_terms(spec: TrialSpec, excitation: Excitation | None, h: float) -> list[ExtraTerm]:
    if excitation is not None:
        return [excitation]
    return [] if spec.dob is None else [_observer(spec, spec.dob, h)]


def _observer(spec: TrialSpec, dob: DobSpec, h: float) -> DisturbanceObserver:
    mass = dob.mass if dob.mass is not None else spec.feedforward_mass
    if not mass > 0.0:
        raise ConfigError(
            spec.source, "dob.mass", "the nominal mass in kg (no [feedforward] mass to take)"
        )
    limit = dob.limit if dob.limit is not None else _peak_force(spec)
    try:
        return DisturbanceObserver(dob.bandwidth, h, mass, dob.viscous, limit)
    except ConfigError as err:
        raise ConfigError(spec.source, f"dob.{err.key}", err.expected) from err


def prepare_trial(
    spec: TrialSpec,
    *,
    output: Path | None = None,
    force: bool = False,
    bus_config: BusConfig | None = None,
) -> PreparedTrial:
    """Check and build everything a trial needs (reference, controller, compensator, bus, bus
    load, output file, the plant with its overrides) without starting anything.

    The drive is emulated unless the trial has a ``[bus]`` table (or ``--real-drive`` gave it
    one); ``bus_config`` is the bus to use, by default a fresh port for an emulated drive and
    the ``[bus]`` table resolved the python-can way for a real one."""
    base_dir = Path(spec.source).parent if spec.source.endswith(".toml") else None
    reference = build_reference(spec.reference_kind, spec.reference, spec.source, base_dir)
    plan = plan_trial(spec, reference, output)
    check_plant_overrides(spec)
    if plan.output.exists() and not force:
        raise RecordingExistsError(plan.output, "exists")
    h = 1.0 / plan.rate
    if spec.axes:
        check_stand_in(spec)
    law, spec = _law(spec, reference, h)
    pdo = PLANS[spec.pdo]
    description, spec, pdo = _described(spec, pdo)
    if not spec.axes:
        spec = _resolved_limits(spec, reference, h, description, law)
    emulated = spec.bus is None
    if bus_config is not None:
        config = bus_config
    elif spec.bus is None:
        config = BusConfig.for_trial()
    else:
        b = spec.bus
        config = BusConfig.resolve(b.interface, b.channel, b.bitrate, port=b.port)
    trial = PreparedTrial(spec, plan, reference, law, pdo, config, emulated, force)
    if spec.axes:
        trial = _with_axes(trial, h, base_dir)
    trial = replace(trial, description=description)
    dictionary = description.dictionary() if description is not None else None
    n = len(trial.axis_trials())
    check_plans([pdo] * n, plan.rate, config.bitrate, source=spec.source, dictionary=dictionary)
    return trial


def _described(spec: TrialSpec, pdo: PdoPlan) -> tuple[DriveDescription | None, TrialSpec, PdoPlan]:
    """The trial's drive description (``spec.drive``; for an emulated plant whose preset names
    its drive's EDS, the one that plant gives), the trial on its node id, and the PDO plan: the
    drive's own when its mapping is fixed."""
    if spec.drive is None:
        description = _emulated_description(spec)
        if description is None:
            return None, spec, pdo
        dictionary = description.dictionary()
        if mapping_is_fixed(dictionary):
            pdo = fixed_plan(dictionary, description.eds.name)
        return description, spec, pdo
    if spec.axes:
        raise ConfigError(
            str(spec.drive), "-", f"one axis (a description is one drive); {spec.source} has "
            f"{len(spec.axes)}",
        )  # fmt: skip
    description = load_description(spec.drive)
    dictionary = description.dictionary()
    if mapping_is_fixed(dictionary):
        pdo = fixed_plan(dictionary, description.eds.name)
    return description, replace(spec, node_id=description.node_id), pdo


def _emulated_description(spec: TrialSpec) -> DriveDescription | None:
    """The description of an emulated drive whose plant preset names its own EDS: its units
    are the plant's (what a commissioning engineer would write down for it)."""
    if spec.bus is not None:
        return None
    from drive_emulator.presets import load_preset

    preset = load_preset(spec.plant)
    if preset.drive_eds is None:
        return None
    if spec.axes:
        raise ConfigError(
            spec.source, "plant", f"one axis on plant {preset.name} (its drive has its own EDS)"
        )
    axis = preset.axis(spec.axis)
    return DriveDescription(
        source=f"plant preset {preset.name}", eds=preset.drive_eds, node_id=spec.node_id,
        rated_torque=axis.motor.rated_torque, counts_per_rev=axis.encoder.counts_per_rev,
        feed_per_rev=axis.transmission.lead,
    )  # fmt: skip


def _law(spec: TrialSpec, reference: Reference, h: float) -> tuple[ControlLaw, TrialSpec]:
    """The control law of one axis (``spec``'s controller, compensator, feedforward, DOB and
    force limit), and the spec with the compensator parameters it got."""
    excitation = _excitation(spec)
    controller = build_controller(spec.controller_kind, spec.controller, h, spec.source)
    controller = _gated(controller, excitation)
    compensator, spec = _compensator(spec, h)
    if isinstance(compensator, SincCompensator):
        compensator.widen_epsilon(default_epsilon(reference, h))
    law = ControlLaw(
        controller,
        h,
        use_velocity_error=controller.uses_velocity_error,
        mass=spec.feedforward_mass if spec.feedforward_kind == "inertia" else 0.0,
        compensator=compensator,
        extra_terms=_extra_terms(spec, excitation, h),
        ptc=_ptc(spec, reference, h),
        force_limit=_peak_force(spec),
    )
    return law, spec


def _axis_node_ids(spec: TrialSpec) -> list[int]:
    """The node id of each ``[axes.NAME]``: its own, else the trial's node id plus the axis'
    index in the emulated plant preset (a real drive: in the file's order)."""
    order = [a.name for a in spec.axes]
    if spec.bus is None:
        from drive_emulator.presets import load_preset

        order = list(load_preset(spec.plant).axes)
        for axis in spec.axes:
            if axis.name not in order:
                raise ConfigError(
                    spec.source, f"axes.{axis.name}", f"an axis of plant {spec.plant}: "
                    f"one of {', '.join(order)}",
                )  # fmt: skip
    ids = [a.node_id or spec.node_id + order.index(a.name) for a in spec.axes]
    if len(set(ids)) != len(ids):
        raise ConfigError(spec.source, "axes", f"one node id per axis, got {ids}")
    return ids


def _with_axes(trial: PreparedTrial, h: float, base_dir: Path | None) -> PreparedTrial:
    """``trial`` with the trial of each ``[axes.NAME]``: its node id, its reference (its own
    table, else the trial's, a circle's component: by name for axes named x and y, else by
    the axis' place in node-id order, the lowest node id X, the cosine; never by the order the
    file gives the tables in) and law."""
    spec = trial.spec
    axes = []
    node_ids = _axis_node_ids(spec)
    names = [a.name.lower() for a in spec.axes]
    if sorted(names) == ["x", "y"]:
        places = {node: ("x", "y").index(name) for node, name in zip(node_ids, names, strict=True)}
    else:
        places = {node: place for place, node in enumerate(sorted(node_ids))}
    for axis, node_id in zip(spec.axes, node_ids, strict=True):
        index = places[node_id]
        one = replace(
            spec, axis=axis.name, node_id=node_id, axes=(),
            controller_kind=axis.controller_kind, controller=axis.controller,
            compensator_kind=axis.compensator_kind, compensator=axis.compensator,
            feedforward_kind="inertia", feedforward_mass=axis.feedforward_mass,
        )  # fmt: skip
        reference = trial.reference
        if axis.reference_kind is not None:
            reference = build_reference(axis.reference_kind, axis.reference, spec.source, base_dir)
        elif isinstance(reference, CircleAxis):
            try:
                reference = reference.path.axis(index)
            except ConfigError as err:
                raise with_source(err, spec.source) from err
        law, one = _law(one, reference, h)
        one = _resolved_limits(one, reference, h, None, law)  # a description is one drive
        axes.append(replace(trial, spec=one, reference=reference, law=law))
    # the parameters each compensator got (the identified ones, for a kind alone), recorded
    resolved = tuple(
        replace(a, compensator=t.spec.compensator, limits=t.spec.limits)
        for a, t in zip(spec.axes, axes, strict=True)
    )
    first = axes[0]
    spec = replace(spec, axes=resolved, compensator=first.spec.compensator)
    axes.sort(key=lambda a: a.spec.node_id)
    return replace(trial, spec=spec, law=first.law, reference=first.reference, axes=tuple(axes))
