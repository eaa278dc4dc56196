"""Trial files: what a trial runs, read strictly from TOML.

A trial names a plant (a preset of the emulated drive, or a real drive reached through the
``[bus]`` table), a controller, a reference, an optional friction compensator, the cycle rate,
the duration, lockstep or real time, a seed and where the recording goes. Shipped trials live
in ``hil/trial/presets/``; ``hil run NAME`` takes one of them, ``hil run FILE.toml`` a file.
Every key is checked; an error names the file, the key and what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from hil.link.cyclic import Mode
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
    [kg] (None: the feedforward mass), ``viscous`` [N s/m], bound ``limit`` [N]."""

    bandwidth: float
    mass: float | None = None
    viscous: float = 0.0
    limit: float = 200.0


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

    def with_overrides(self, **changes: Any) -> TrialSpec:
        """A copy with command-line overrides (None values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


TRIALS = ShippedFiles("hil.trial", "presets", "trial")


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


def parse_trial(data: Mapping[str, Any], source: str, text: str = "") -> TrialSpec:
    """Build a :class:`TrialSpec` from parsed TOML ``data``; ``source`` names the file."""
    root = Table(data, source)
    name = root.string("name")
    description = root.string("description", "")
    plant = root.string("plant")
    axis = root.string("axis", "") or None
    rate = root.number("rate", 0.0, at_least=0.0, at_most=100_000.0, unit="Hz") or None
    duration = root.number("duration", 0.0, at_least=0.0, at_most=86_400.0, unit="s") or None
    mode = Mode(root.string("mode", Mode.LOCKSTEP.value, choices=MODES))
    seed = root.integer("seed", 0, at_least=0, at_most=2**32 - 1)
    pdo = root.string("pdo", "compact", choices=sorted(PLANS))
    node_id = root.integer("node_id", 1, at_least=1, at_most=127)
    output_text = root.string("output", "")
    limits = None
    if root.has("position_limits"):
        low, high = root.numbers("position_limits", length=2, unit="m")
        if not low < high:
            raise root.error(
                "position_limits", f"expected [low, high] with low < high, got {[low, high]}"
            )
        limits = (low, high)
    controller_t = root.table("controller")
    assert controller_t is not None
    controller_kind = controller_t.string("kind")
    controller = _plain(controller_t, skip=("kind",))
    reference_t = root.table("reference")
    assert reference_t is not None
    reference_kind = reference_t.string("kind")
    reference = _plain(reference_t, skip=("kind",))
    feedforward_t = root.table("feedforward", required=False)
    mass = 0.0
    if feedforward_t is not None:
        mass = feedforward_t.number("mass", 0.0, at_least=0.0, at_most=1e6, unit="kg")
        feedforward_t.finish()
    compensator_t = root.table("compensator", required=False)
    compensator_kind = "none"
    compensator: dict[str, Any] = {}
    if compensator_t is not None:
        compensator_kind = compensator_t.string("kind")
        compensator = _plain(compensator_t, skip=("kind",))
    dob_t = root.table("dob", required=False)
    dob = None
    if dob_t is not None:
        dob = DobSpec(
            bandwidth=dob_t.number("bandwidth", above=0.0, unit="Hz"),
            mass=dob_t.number("mass", above=0.0, unit="kg") if dob_t.has("mass") else None,
            viscous=dob_t.number("viscous", 0.0, at_least=0.0, unit="N s/m"),
            limit=dob_t.number("limit", 200.0, above=0.0, unit="N"),
        )
        dob_t.finish()
    bus_t = root.table("bus", required=False)
    bus = None
    if bus_t is not None:
        bus = BusSpec(
            interface=bus_t.string("interface", "") or None,
            channel=bus_t.string("channel", "") or None,
            bitrate=bus_t.integer("bitrate", 0, at_least=0, at_most=10_000_000) or None,
            port=bus_t.integer("port", 0, at_least=0, at_most=65535) or None,
        )
        bus_t.finish()
    root.finish()
    return TrialSpec(
        name=name,
        description=description,
        source=source,
        text=text,
        plant=plant,
        axis=axis,
        rate=rate,
        duration=duration,
        mode=mode,
        seed=seed,
        pdo=pdo,
        node_id=node_id,
        controller_kind=controller_kind,
        controller=controller,
        reference_kind=reference_kind,
        reference=reference,
        feedforward_mass=mass,
        compensator_kind=compensator_kind,
        compensator=compensator,
        bus=bus,
        output=Path(output_text) if output_text else None,
        position_limits=limits,
        dob=dob,
    )
