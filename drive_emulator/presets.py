"""Plant presets: TOML files shipped in ``drive_emulator/presets/``, read strictly.

A preset names one plant (``hapticmaster-z``, ``ballscrew-x``, ``xy-stage``) with one table per
axis under ``[axes.NAME]``; an axis may ``inherit`` another axis of the same file and override
some of its keys, a whole preset may take another shipped one as its ``base`` and change some of
its keys. ``drive_eds`` names the EDS of the drive that serves the plant (a file in
``protocols/drives``, or a path relative to the preset), default the shipped ``drive.eds``; that
drive's motor data in the EDS (0x6076, 0x608F) must be the plant's.

Every key is checked: a missing or out-of-range value, or an unknown key, fails
at load with a message naming the file, the key and the allowed range. A trial's plant
overrides (:mod:`drive_emulator.overrides`) change every axis table before it is checked; an
error they cause names the override, not the preset file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from drive_emulator.overrides import PlantOverrides
from drive_emulator.params import (
    AxisParams,
    EncoderParams,
    FrictionKind,
    FrictionParams,
    FrictionSite,
    FrictionVariationParams,
    MotorParams,
    RippleHarmonic,
    RippleParams,
    RollingParams,
    TachoParams,
    TimingParams,
    TransmissionParams,
)
from drive_emulator.preset_files import PRESETS, preset_names, preset_path
from friction.config import read_gms, read_lugre, read_stribeck_curve
from kernel.errors import ConfigError
from kernel.tables import Table, deep_merge, read_toml
from protocols import od

__all__ = ["PRESETS", "PlantPreset", "load_preset", "parse_preset", "preset_names", "preset_path"]

FRICTION_MODELS: tuple[str, ...] = ("gms", "lugre", "rolling", "static", "none")
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True)
class PlantPreset:
    """A named plant: one or more axes sharing a cycle rate [Hz]."""

    name: str
    description: str
    cycle_rate: float
    axes: Mapping[str, AxisParams]
    source: str
    drive_eds: Path | None = None
    """The EDS of the drive serving the plant; None: the shipped ``drive.eds``."""

    def axis(self, name: str | None = None) -> AxisParams:
        """The axis called ``name``, or the only axis when ``name`` is None."""
        if name is None:
            if len(self.axes) != 1:
                raise ConfigError(
                    self.source,
                    "axes",
                    f"has {len(self.axes)} axes; name one of {', '.join(self.axes)}",
                )
            return next(iter(self.axes.values()))
        if name not in self.axes:
            raise ConfigError(
                self.source, f"axes.{name}", f"no such axis; this preset has {', '.join(self.axes)}"
            )
        return self.axes[name]


def load_preset(name: str, overrides: PlantOverrides | None = None) -> PlantPreset:
    """Load a shipped preset by name, or a preset file by path (ending in ``.toml``), with
    ``overrides`` applied to every axis."""
    path = preset_path(name)
    return parse_preset(preset_data(path), str(path), overrides)


def preset_data(path: Path, depth: int = 0) -> dict[str, Any]:
    """A preset file's TOML with its ``base`` preset (a shipped name) merged under it."""
    data = read_toml(path)
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str) or depth > 4 or base == data.get("name"):
        raise ConfigError(str(path), "base", f"the name of another shipped preset, got {base!r}")
    return deep_merge(preset_data(preset_path(base), depth + 1), data)


def check_override_keys(name: str, overrides: PlantOverrides) -> None:
    """Check that every override names something the preset ``name`` has on each axis (a
    replacement's value, a scale's quantities), not the values they give (which only the
    preset's parser judges: :func:`load_preset`).

    :raises ConfigError: naming the override's source and key."""
    path = preset_path(name)
    data = preset_data(path)
    raw_axes = data.get("axes")
    if not isinstance(raw_axes, Mapping):
        return  # the preset's own error, from load_preset
    for axis_name in raw_axes:
        merged = _inherited(raw_axes, axis_name, str(path))
        overrides.apply(merged, where=f"plant {data.get('name', name)} axis {axis_name}")


def parse_preset(
    data: Mapping[str, Any], source: str, overrides: PlantOverrides | None = None
) -> PlantPreset:
    """Build a preset from parsed TOML ``data``; ``source`` names the file in errors.

    ``overrides`` change every axis table (``inherit`` merged) before it is checked; an error
    they cause names the override's source and key (:meth:`PlantOverrides.explain`)."""
    root = Table(data, source)
    name = root.string("name")
    description = root.string("description", "")
    cycle_rate = root.number("cycle_rate", at_least=1.0, at_most=100_000.0, unit="Hz")
    axes_table = root.table("axes")
    assert axes_table is not None
    raw_axes = cast(Mapping[str, Any], data["axes"])
    if not raw_axes:
        raise ConfigError(source, "axes", "expected at least one [axes.NAME] table")
    axes: dict[str, AxisParams] = {}
    for axis_name in axes_table.names():
        merged = _inherited(raw_axes, axis_name, source)
        full_name, key = f"{name}.{axis_name}", f"axes.{axis_name}"
        if not overrides:
            axes[axis_name] = _axis(Table(merged, source, key), full_name, description, cycle_rate)
        else:
            where = f"plant {name} axis {axis_name}"
            changed = overrides.apply(merged, where=where)
            try:
                axis = _axis(Table(changed, source, key), full_name, description, cycle_rate)
            except ConfigError as err:
                # the preset's own error, if it has one without the overrides
                _axis(Table(merged, source, key), full_name, description, cycle_rate)
                raise overrides.explain(err, merged, key, where) from err
            axes[axis_name] = axis
        axes_table.table(axis_name)
    drive_eds = _drive_eds(root, source, axes)
    root.finish()
    return PlantPreset(name, description, cycle_rate, axes, source, drive_eds)


def _drive_eds(root: Table, source: str, axes: Mapping[str, AxisParams]) -> Path | None:
    """The ``drive_eds`` key: a shipped drive EDS or a path relative to the preset; its motor
    rated torque 0x6076 and encoder increments 0x608F:1 (defaults) must be each axis' own."""
    name = root.string("drive_eds", "")
    if not name:
        return None
    relative = Path(source).parent / name
    path = relative if relative.is_file() else od.shipped_drive_eds(name)
    dictionary = od.load(1, path)
    for axis_name, axis in axes.items():
        stated = {
            (0x6076, 0): round(axis.motor.rated_torque * 1000.0),
            (0x608F, 1): axis.encoder.counts_per_rev,
        }
        for (index, sub), value in stated.items():
            if (index, sub) in dictionary and dictionary.entry(index, sub).default != value:
                raise root.error(
                    "drive_eds",
                    f"an EDS whose 0x{index:04X}:{sub:02X} is axis {axis_name}'s {value} "
                    f"({path.name} says {dictionary.entry(index, sub).default!r})",
                )
    return path


def _inherited(
    raw_axes: Mapping[str, Any], axis_name: str, source: str, depth: int = 0
) -> dict[str, Any]:
    own = raw_axes[axis_name]
    if not isinstance(own, Mapping):
        raise ConfigError(source, f"axes.{axis_name}", "expected a table")
    parent_name = own.get("inherit")
    if parent_name is None:
        return dict(own)
    if depth > 8 or parent_name not in raw_axes or parent_name == axis_name:
        raise ConfigError(
            source,
            f"axes.{axis_name}.inherit",
            f"expected the name of another axis, got {parent_name!r}",
        )
    merged = deep_merge(_inherited(raw_axes, parent_name, source, depth + 1), own)
    merged.pop("inherit", None)
    return merged


def _axis(t: Table, name: str, description: str, cycle_rate: float) -> AxisParams:
    velocity_source = t.string("velocity_source", "encoder", choices=("tacho", "encoder"))
    motor = _motor(_sub(t, "motor"))
    transmission = _transmission(_sub(t, "transmission"), motor)
    friction = _friction(_sub(t, "friction"), transmission)
    encoder = _encoder(_sub(t, "encoder"))
    tacho_t = t.table("tacho", required=False)
    tacho = _tacho(tacho_t) if tacho_t is not None else None
    if velocity_source == "tacho" and tacho is None:
        raise t.error("velocity_source", "'tacho' needs a [tacho] table")
    ripple_t = t.table("ripple", required=False)
    ripple = _ripple(ripple_t) if ripple_t is not None else RippleParams()
    timing_t = t.table("timing", required=False)
    timing = _timing(timing_t, cycle_rate) if timing_t is not None else TimingParams()
    t.finish()
    return AxisParams(
        name=name,
        description=description,
        cycle_rate=cycle_rate,
        motor=motor,
        transmission=transmission,
        friction=friction,
        encoder=encoder,
        tacho=tacho,
        ripple=ripple,
        timing=timing,
        velocity_source=cast(Any, velocity_source),
    )


def _sub(t: Table, name: str) -> Table:
    sub = t.table(name)
    assert sub is not None
    return sub


def _motor(t: Table) -> MotorParams:
    m = MotorParams(
        torque_constant=t.number("torque_constant", above=0.0, unit="N m/A"),
        peak_current=t.number("peak_current", above=0.0, unit="A"),
        rated_current=t.number("rated_current", above=0.0, unit="A"),
        rotor_inertia=t.number("rotor_inertia", above=0.0, unit="kg m^2"),
        viscous=t.number("viscous", 0.0, at_least=0.0, unit="N m s/rad"),
    )
    if m.rated_current > m.peak_current:
        raise t.error(
            "rated_current", f"{m.rated_current:g} A exceeds peak_current {m.peak_current:g} A"
        )
    if m.max_torque / m.rated_torque > 32.767:
        raise t.error(
            "rated_current", "peak torque must stay within 32767 per mille of rated torque"
        )
    t.finish()
    return m


def _torsion_for_mode(
    masses: tuple[float, float, float], coupling: float, frequency: float
) -> float | None:
    """The motor-shaft torsion stiffness [N/m, linear at the nut] that gives the chain rotor -
    torsion - screw - ``coupling`` [N/m] - load (``masses`` [kg]) its highest natural frequency
    at ``frequency`` [Hz]; None when no stiffness does (``frequency`` at or below the
    screw-load mode with the rotor free, :func:`_screw_load_mode`). The chain's modes
    lambda = omega^2 solve lambda^2 - lambda (k1 a + k2 b) + k1 k2 c = 0 (a = 1/m1 + 1/m2,
    b = 1/m2 + 1/m3, c = (m1 + m2 + m3) / (m1 m2 m3)): linear in k1 for a given lambda, and
    the root is the higher one for every k1 > 0."""
    rotor, screw, load = masses
    lam = (2.0 * math.pi * frequency) ** 2
    a, b = 1.0 / rotor + 1.0 / screw, 1.0 / screw + 1.0 / load
    c = (rotor + screw + load) / (rotor * screw * load)
    if not frequency > _screw_load_mode(masses, coupling):
        return None
    return lam * (lam - coupling * b) / (lam * a - coupling * c)


def _screw_load_mode(masses: tuple[float, float, float], coupling: float) -> float:
    """[Hz] the screw-load mode with the rotor free: the least highest mode any torsion gives."""
    _, screw, load = masses
    return math.sqrt(coupling * (1.0 / screw + 1.0 / load)) / (2.0 * math.pi)


def _transmission(t: Table, motor: MotorParams) -> TransmissionParams:
    lead = t.number("lead", above=0.0, unit="m/rev")
    radius = lead / (2.0 * math.pi)
    load_mass = t.number("load_mass", above=0.0, unit="kg")
    screw_inertia = t.number("screw_inertia", 0.0, at_least=0.0, unit="kg m^2")
    torsion = t.boolean("torsion", False)
    rotor_mass = motor.rotor_inertia / radius**2
    screw_mass = screw_inertia / radius**2
    # The structural mode: the screw side (rotor and screw; the shaft is far stiffer) against load.
    screw_side = rotor_mass + screw_mass
    if torsion and screw_mass <= 0:
        raise t.error("screw_inertia", "must be > 0 kg m^2 when torsion = true")
    reduced = screw_side * load_mass / (screw_side + load_mass)
    if t.has("coupling_stiffness") and t.has("coupling_resonance"):
        raise t.error(
            "coupling_resonance", "give coupling_stiffness or coupling_resonance, not both"
        )
    if t.has("coupling_resonance"):
        f = t.number("coupling_resonance", above=0.0, unit="Hz")
        stiffness = (2.0 * math.pi * f) ** 2 * reduced
    else:
        stiffness = t.number("coupling_stiffness", above=0.0, unit="N/m")
    if t.has("coupling_damping_ratio"):
        zeta = t.number("coupling_damping_ratio", at_least=0.0, at_most=2.0)
        damping = 2.0 * zeta * math.sqrt(stiffness * reduced)
    else:
        damping = t.number("coupling_damping", 0.0, at_least=0.0, unit="N s/m")
    load_viscous = t.number("load_viscous", 0.0, at_least=0.0, unit="N s/m")
    torsion_f = t.number("torsion_resonance", 870.0, above=0.0, unit="Hz")
    torsion_zeta = t.number("torsion_damping_ratio", 0.0, at_least=0.0, at_most=2.0)
    torsion_stiffness = torsion_damping = 0.0
    if torsion:
        # the whole chain's mode at torsion_f (the pair alone at it: 879.5 Hz on the HapticMaster)
        masses = (rotor_mass, screw_mass, load_mass)
        k_lin = _torsion_for_mode(masses, stiffness, torsion_f)
        if k_lin is None:
            floor = _screw_load_mode(masses, stiffness)
            raise t.error(
                "torsion_resonance", f"above {floor:.4g} Hz (the screw-load mode with the rotor "
                "free: the chain's highest mode, which torsion_resonance is, lies above it)",
            )  # fmt: skip
        mu = rotor_mass * screw_mass / (rotor_mass + screw_mass)
        torsion_stiffness = k_lin * radius**2
        torsion_damping = 2.0 * torsion_zeta * math.sqrt(k_lin * mu) * radius**2
    t.finish()
    return TransmissionParams(
        lead=lead,
        load_mass=load_mass,
        coupling_stiffness=stiffness,
        coupling_damping=damping,
        load_viscous=load_viscous,
        screw_inertia=screw_inertia,
        torsion_stiffness=torsion_stiffness,
        torsion_damping=torsion_damping,
    )


def _friction(t: Table, transmission: TransmissionParams) -> FrictionParams:
    kind = cast(FrictionKind, t.string("model", choices=FRICTION_MODELS))
    site = cast(FrictionSite, t.string("site", "screw", choices=("screw", "load")))
    curve = read_stribeck_curve(t) if kind in ("gms", "lugre", "static") else None
    gms = lugre = rolling = None
    if kind == "gms":
        gms = read_gms(_sub(t, "gms"))
    elif kind == "lugre":
        lugre = read_lugre(_sub(t, "lugre"))
    elif kind == "rolling":
        r = _sub(t, "rolling")
        if r.has("amplitude") == r.has("amplitude_torque"):
            raise r.error(
                "amplitude", "give exactly one of amplitude [N] or amplitude_torque [N m]"
            )
        if r.has("amplitude"):
            amplitude = r.number("amplitude", above=0.0, unit="N")
        else:
            torque = r.number("amplitude_torque", above=0.0, unit="N m")
            amplitude = torque / transmission.radius
        rolling = RollingParams(
            amplitude=amplitude,
            presliding_displacement=r.number("presliding_displacement", above=0.0, unit="m"),
            viscous=r.number("viscous", 0.0, at_least=0.0, unit="N s/m"),
        )
        r.finish()
    vt = t.table("variation", required=False)
    variation = FrictionVariationParams()
    if vt is not None:
        stroke = vt.numbers("stroke", (-0.10, 0.15), length=2, unit="m")
        if stroke[1] <= stroke[0]:
            raise vt.error("stroke", "expected [low, high] with high > low")
        variation = FrictionVariationParams(
            trend=vt.number("trend", 0.0, at_least=0.0, at_most=0.5),
            spread=vt.number("spread", 0.0, at_least=0.0, at_most=0.5),
            shortest_wavelength=vt.number("shortest_wavelength", 0.005, above=0.0, unit="m"),
            longest_wavelength=vt.number("longest_wavelength", 0.05, above=0.0, unit="m"),
            stroke=(stroke[0], stroke[1]),
        )
        if variation.longest_wavelength < variation.shortest_wavelength:
            raise vt.error("longest_wavelength", "expected >= shortest_wavelength")
        vt.finish()
    t.finish()
    return FrictionParams(kind, site, curve, gms, lugre, rolling, variation)


def _encoder(t: Table) -> EncoderParams:
    e = EncoderParams(
        counts_per_rev=t.integer("counts_per_rev", at_least=4, at_most=2**31 - 1),
        linear_scale_resolution=t.number("linear_scale_resolution", 0.0, at_least=0.0, unit="m"),
    )
    t.finish()
    return e


def _tacho(t: Table) -> TachoParams:
    p = TachoParams(
        gain=t.number("volts_per_krpm", above=0.0, unit="V/krpm") * RPM_PER_RAD_S / 1000.0,
        offset=t.number("offset", 0.0, unit="V"),
        ripple=t.number("ripple", 0.0, at_least=0.0, at_most=0.5),
        ripple_per_rev=t.integer("ripple_per_rev", 1, at_least=1, at_most=1000),
        noise=t.number("noise", 0.0, at_least=0.0, unit="V"),
        adc_range=t.number("adc_range", 10.0, above=0.0, unit="V"),
        adc_bits=t.integer("adc_bits", 16, at_least=2, at_most=32),
        offset_time_constant=t.number(
            "offset_time_constant", 0.0, at_least=0.0, at_most=3600.0, unit="s"
        ),
    )
    t.finish()
    return p


def _harmonics(t: Table, name: str, at_most: float | None = None) -> tuple[RippleHarmonic, ...]:
    """The harmonics of one ripple, amplitudes relative (at most ``at_most``)."""
    out = []
    for h in t.tables(name):
        out.append(
            RippleHarmonic(
                per_rev=h.integer("per_rev", at_least=1, at_most=10_000),
                amplitude=h.number("amplitude", at_least=0.0, at_most=at_most),
                phase=h.number("phase", 0.0),
            )
        )
        h.finish()
    return tuple(out)


def _ripple(t: Table) -> RippleParams:
    r = RippleParams(
        commutation=_harmonics(t, "commutation", at_most=0.5), slot=_harmonics(t, "slot")
    )
    t.finish()
    return r


def _timing(t: Table, cycle_rate: float) -> TimingParams:
    period = 1.0 / cycle_rate
    p = TimingParams(
        substeps=t.integer("substeps", 8, at_least=1, at_most=1000),
        latency=t.number("latency", 0.0, at_least=0.0, at_most=period, unit="s"),
        jitter=t.number("jitter", 0.0, at_least=0.0, at_most=period / 10.0, unit="s"),
    )
    t.finish()
    return p
