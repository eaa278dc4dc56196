"""Trial files: what a trial runs, read strictly from TOML.

A trial names a plant (a preset of the emulated drive, or a real drive reached through the
``[bus]`` table), a controller, a reference, an optional friction compensator, the cycle rate,
the duration, lockstep or real time, a seed, where the recording goes, the controller side's
``[limits]`` (:mod:`hil.control.supervisor`: each key left out gets its default from the plant
and the reference) and, for an emulated drive, ``[plant_overrides]`` (changes to the emulated
plant that the compensator does not see, :mod:`drive_emulator.overrides`). Shipped trials live
in ``hil/trial/presets/``; ``hil run NAME`` takes one of them, ``hil run FILE.toml`` a file.
Every key is checked; an error names the file, the key and what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from drive_emulator.overrides import PlantOverrides, parse_overrides
from drive_emulator.preset_files import preset_path
from hil.link.mode import Mode
from hil.link.pdo_plan import PLANS
from kernel.errors import ConfigError
from kernel.tables import ShippedFiles, Table, read_toml

DEFAULT_TRIAL = "hapticmaster-pd-gms"
MODES = tuple(m.value for m in Mode)


@dataclass(frozen=True)
class BusSpec:
    """How to reach the drive: ``None`` fields are resolved the python-can way; with no
    ``[bus]`` table at all the runner starts an emulated drive on a bus of its own."""

    interface: str | None = None
    channel: str | None = None
    bitrate: int | None = None
    port: int | None = None


@dataclass(frozen=True)
class DobSpec:
    """000's inverse-model disturbance observer: low-pass ``bandwidth`` [Hz], nominal ``mass``
    [kg] (None: the feedforward mass), ``viscous`` [N s/m], bound ``limit`` [N] (None: the
    emulated plant's peak force at the nut, as the drive's 0x6072 bounds the command)."""

    bandwidth: float
    mass: float | None = None
    viscous: float = 0.0
    limit: float | None = None  # None: the emulated plant's peak force (inf on a real drive)


@dataclass(frozen=True)
class AxisSpec:
    """One axis of a multi-axis trial (``[axes.NAME]``): its own controller, compensator,
    inertia feedforward mass [kg] and, optionally, reference (None: the trial's ``[reference]``,
    or its component for a ``circle``). ``node_id`` None: the trial's node id plus the axis'
    index in the plant preset (the emulated drive numbers its axes so)."""

    name: str
    controller_kind: str
    controller: Mapping[str, Any]
    compensator_kind: str = "none"
    compensator: Mapping[str, Any] = field(default_factory=dict)
    feedforward_mass: float = 0.0
    reference_kind: str | None = None
    reference: Mapping[str, Any] = field(default_factory=dict)
    node_id: int | None = None
    limits: Mapping[str, Any] = field(default_factory=dict)
    """The axis' limits as resolved by :func:`hil.trial.prepare.prepare_trial` (every key:
    the trial's ``[limits]`` and the defaults of this axis' plant and reference)."""


@dataclass(frozen=True)
class TrialSpec:
    """One trial, all SI. ``text`` is the file as written (it goes into the recording)."""

    name: str
    description: str
    source: str
    text: str
    plant: str
    axis: str | None
    rate: float | None  # Hz; None: the plant preset's cycle rate
    duration: float | None  # s; None: the reference's duration
    mode: Mode
    seed: int
    pdo: str
    node_id: int
    controller_kind: str
    controller: Mapping[str, Any]
    reference_kind: str
    reference: Mapping[str, Any]
    feedforward_mass: float  # kg
    compensator_kind: str
    compensator: Mapping[str, Any] = field(default_factory=dict)
    bus: BusSpec | None = None
    output: Path | None = None
    position_limits: tuple[float, float] | None = None  # m: the drive faults beyond them
    dob: DobSpec | None = None  # disturbance observer, None: off
    feedforward_kind: str = "inertia"  # or "ptc" (000's perfect tracking)
    feedforward_viscous: float = 0.0  # N s/m: the nominal plant's b (ptc)
    plant_overrides: PlantOverrides | None = None  # the emulated plant's, unseen by the controller
    axes: tuple[AxisSpec, ...] = ()  # a multi-axis trial's ``[axes.NAME]``; () for one axis
    compensator_parameters: Path | None = None  # a parameter file instead of the shipped preset
    excitation_kind: str = "none"  # identification's excitation force (recorded as u_extra)
    excitation: Mapping[str, Any] = field(default_factory=dict)
    drive: Path | None = None  # a real drive's description (hil run --drive FILE)
    limits: Mapping[str, Any] = field(default_factory=dict)
    """The ``[limits]`` keys given (SI); once prepared, every key, the defaults included."""

    def with_overrides(self, **changes: Any) -> TrialSpec:
        """A copy with command-line overrides (None values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


TRIALS = ShippedFiles("hil.trial", "presets", "trial")


def check_plant(spec: TrialSpec) -> None:
    """Refuse at once a plant that names no emulated plant (a shipped preset or a preset file),
    for a trial on the emulated drive.

    :raises ConfigError: naming the shipped presets, or the file that is not there.
    """
    if spec.bus is not None:
        return
    path = preset_path(spec.plant)
    if not path.is_file():
        raise ConfigError(str(path), "-", "plant preset file not found")


def trial_names() -> list[str]:
    """The trials shipped with the bench."""
    return TRIALS.names()


def trial_path(name: str) -> Path:
    """A shipped trial by name, or a trial file by path (ending in ``.toml``)."""
    return TRIALS.path(name)


def load_trial(name: str) -> TrialSpec:
    """Read and check a trial (shipped name or file path)."""
    path = trial_path(name)
    data = read_toml(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(str(path), "-", f"cannot be read as UTF-8 text ({err})") from err
    return parse_trial(data, str(path), text)


def _plain(table: Table | None, *, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """The raw keys of a sub-table, for a factory that checks them itself."""
    if table is None:
        return {}
    return {k: table.raw(k) for k in table.names() if k not in skip}


def _kind_and_params(table: Table | None, default: str = "none") -> tuple[str, dict[str, Any]]:
    """A ``[controller]``/``[reference]``/``[compensator]`` table: its ``kind`` and the rest."""
    if table is None:
        return default, {}
    return table.string("kind"), _plain(table, skip=("kind",))


def _compensator(root: Table, source: str) -> tuple[str, dict[str, Any], Path | None]:
    """The ``[compensator]`` table: its kind, and its parameters or the ``parameters`` file
    (a compensator preset's format, relative to the trial file) they are read from."""
    kind, params = _kind_and_params(root.table("compensator", required=False))
    if "parameters" not in params:
        return kind, params, None
    raw = params.pop("parameters")
    if not isinstance(raw, str) or not raw:
        raise root.error("compensator.parameters", f"a parameter file name, got {raw!r}")
    if params:
        raise root.error(
            "compensator.parameters",
            f"either a parameters file or the parameters, not both (also {', '.join(params)})",
        )
    path = Path(raw)
    if not path.is_absolute() and source.endswith(".toml"):
        path = Path(source).parent / path
    return kind, {}, path


def _position_limits(root: Table) -> tuple[float, float] | None:
    if not root.has("position_limits"):
        return None
    low, high = root.numbers("position_limits", length=2, unit="m")
    if not low < high:
        raise root.error("position_limits", f"[low, high] with low < high, got {[low, high]}")
    return low, high


_COUNTS = ("stale_cycles", "missed_deadlines")
_FRACTIONS = ("stale_fraction", "missed_fraction")


def _limits(root: Table) -> dict[str, Any]:
    """The ``[limits]`` table (:class:`hil.control.supervisor.Limits`): the keys given, each
    checked; a key left out gets its default when the trial is prepared."""
    table = root.table("limits", required=False)
    if table is None:
        return {}
    # here, not at the top: a trial is checked before the controllers (numpy) are loaded
    from hil.control.supervisor import LIMIT_KEYS, LIMIT_UNITS

    given: dict[str, Any] = {}
    for key in LIMIT_KEYS:
        if not table.has(key):
            continue
        if key in _COUNTS:
            given[key] = table.integer(key, at_least=1, at_most=1_000_000)
        elif key in _FRACTIONS:
            given[key] = table.number(key, above=0.0, at_most=1.0)
        else:
            given[key] = table.number(key, above=0.0, unit=LIMIT_UNITS[key])
    table.finish()
    return given


FEEDFORWARDS = ("inertia", "ptc")


def _feedforward(root: Table) -> tuple[str, float, float]:
    """The ``[feedforward]`` table: kind (``inertia``: m a_r; ``ptc``: 000's perfect tracking
    of the nominal plant m x'' + b x' = u), mass m [kg], viscous b [N s/m] (ptc only)."""
    table = root.table("feedforward", required=False)
    if table is None:
        return "inertia", 0.0, 0.0
    kind = table.string("kind", "inertia", choices=FEEDFORWARDS)
    if kind == "ptc":
        mass = table.number("mass", above=0.0, at_most=1e6, unit="kg")
        viscous = table.number("viscous", 0.0, at_least=0.0, unit="N s/m")
    else:
        mass = table.number("mass", 0.0, at_least=0.0, at_most=1e6, unit="kg")
        viscous = 0.0
    table.finish()
    return kind, mass, viscous


def _dob(root: Table) -> DobSpec | None:
    table = root.table("dob", required=False)
    if table is None:
        return None
    dob = DobSpec(
        bandwidth=table.number("bandwidth", above=0.0, unit="Hz"),
        mass=table.number("mass", above=0.0, unit="kg") if table.has("mass") else None,
        viscous=table.number("viscous", 0.0, at_least=0.0, unit="N s/m"),
        limit=table.number("limit", above=0.0, unit="N") if table.has("limit") else None,
    )
    table.finish()
    return dob


def _bus(root: Table) -> BusSpec | None:
    table = root.table("bus", required=False)
    if table is None:
        return None
    bus = BusSpec(
        interface=table.string("interface", "") or None,
        channel=table.string("channel", "") or None,
        bitrate=table.integer("bitrate", 0, at_least=0, at_most=10_000_000) or None,
        port=table.integer("port", 0, at_least=0, at_most=65535) or None,
    )
    table.finish()
    return bus


def _plant_overrides(root: Table, source: str, bus: BusSpec | None) -> PlantOverrides | None:
    """The ``[plant_overrides]`` table, checked against a plant when the trial is prepared."""
    if not root.has("plant_overrides"):
        return None
    if bus is not None:
        raise root.error(
            "plant_overrides", "a drive on a [bus] is a real one: it has no emulated plant"
        )
    raw = root.raw("plant_overrides")
    if not isinstance(raw, Mapping):
        raise root.error("plant_overrides", f"a table, got {raw!r}")
    return parse_overrides(raw, source, "plant_overrides")


def _axis(axes: Table, name: str) -> AxisSpec:
    """One ``[axes.NAME]`` table: controller (required), compensator, feedforward (inertia
    mass only), reference, node_id."""
    t = axes.table(name)
    assert t is not None
    controller_kind, controller = _kind_and_params(t.table("controller"))
    compensator_kind, compensator = _kind_and_params(t.table("compensator", required=False))
    mass = 0.0
    ff = t.table("feedforward", required=False)
    if ff is not None:
        ff.string("kind", "inertia", choices=("inertia",))
        mass = ff.number("mass", 0.0, at_least=0.0, at_most=1e6, unit="kg")
        ff.finish()
    ref = t.table("reference", required=False)
    reference_kind, reference = _kind_and_params(ref) if ref is not None else (None, {})
    node_id = t.integer("node_id", 0, at_least=1, at_most=127) if t.has("node_id") else None
    t.finish()
    return AxisSpec(
        name, controller_kind, controller, compensator_kind, compensator, mass,
        reference_kind, reference, node_id,
    )  # fmt: skip


def _axes(root: Table) -> tuple[AxisSpec, ...]:
    """The ``[axes.NAME]`` tables of a multi-axis trial, in the file's order (at least two);
    such a trial has no top-level ``axis``, ``[controller]``, ``[compensator]``, ``[dob]`` or
    ptc ``[feedforward]``: each axis has its own."""
    table = root.table("axes", required=False)
    if table is None:
        return ()
    names = table.names()
    if len(names) < 2:
        raise root.error("axes", f"two or more [axes.NAME] tables, got {len(names)}")
    for key in ("axis", "controller", "compensator", "dob", "feedforward"):
        if root.has(key):
            raise root.error(key, "no top-level key with [axes]: give it per axis in [axes.NAME]")
    return tuple(_axis(table, name) for name in names)


def parse_trial(data: Mapping[str, Any], source: str, text: str = "") -> TrialSpec:
    """Build a :class:`TrialSpec` from parsed TOML ``data``; ``source`` names the file. Keys
    are read (and refused) in the order the file format lists them."""
    root = Table(data, source)
    name, description = root.string("name"), root.string("description", "")
    plant, axis = root.string("plant"), root.string("axis", "") or None
    rate = root.number("rate", 0.0, at_least=0.0, at_most=100_000.0, unit="Hz") or None
    duration = root.number("duration", 0.0, at_least=0.0, at_most=86_400.0, unit="s") or None
    mode = Mode(root.string("mode", Mode.LOCKSTEP.value, choices=MODES))
    seed = root.integer("seed", 0, at_least=0, at_most=2**32 - 1)
    pdo = root.string("pdo", "compact", choices=sorted(PLANS))
    node_id = root.integer("node_id", 1, at_least=1, at_most=127)
    output = root.string("output", "")
    position_limits = _position_limits(root)
    axes = _axes(root)
    reference_kind, reference = _kind_and_params(root.table("reference"))
    if axes:  # the first axis stands for the trial where one axis is asked for
        first = axes[0]
        controller_kind, controller = first.controller_kind, first.controller
        feedforward, mass, viscous = "inertia", first.feedforward_mass, 0.0
        compensator_kind, compensator = first.compensator_kind, first.compensator
        parameters = None
    else:
        controller_kind, controller = _kind_and_params(root.table("controller"))
        feedforward, mass, viscous = _feedforward(root)
        compensator_kind, compensator, parameters = _compensator(root, source)
    excitation_kind, excitation = _kind_and_params(
        root.table("excitation", required=False), default="none"
    )
    dob, bus = _dob(root), _bus(root)
    limits = _limits(root)
    spec = TrialSpec(
        name=name, description=description, source=source, text=text, plant=plant, axis=axis,
        rate=rate, duration=duration, mode=mode, seed=seed, pdo=pdo, node_id=node_id,
        controller_kind=controller_kind, controller=controller,
        reference_kind=reference_kind, reference=reference, feedforward_mass=mass,
        feedforward_kind=feedforward, feedforward_viscous=viscous,
        compensator_kind=compensator_kind, compensator=compensator,
        dob=dob, bus=bus, output=Path(output) if output else None, position_limits=position_limits,
        plant_overrides=_plant_overrides(root, source, bus), axes=axes,
        compensator_parameters=parameters, excitation_kind=excitation_kind,
        excitation=excitation, limits=limits,
    )  # fmt: skip
    root.finish()
    return spec
