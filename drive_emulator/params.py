"""Frozen parameter records of an emulated axis, all SI.

Built by :mod:`drive_emulator.presets` from a TOML preset (where every number is traced to the
source documents or marked as assumed) and consumed by :mod:`drive_emulator.plant`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from friction.config import GMSParams as GMSParams
from friction.config import LuGreParams as LuGreParams
from friction.stribeck import StribeckCurve


@dataclass(frozen=True)
class MotorParams:
    """Motor and amplifier.

    torque_constant [N m/A]; peak_current [A] (amplifier saturation); rated_current [A] (defines
    the rated torque, the reference of CiA 402 per-mille torque); rotor_inertia [kg m^2];
    viscous [N m s/rad] (bearing and motor damping).
    """

    torque_constant: float
    peak_current: float
    rated_current: float
    rotor_inertia: float
    viscous: float = 0.0

    @property
    def rated_torque(self) -> float:
        """Rated torque [N m]."""
        return self.torque_constant * self.rated_current

    @property
    def max_torque(self) -> float:
        """Peak torque the amplifier can produce [N m]."""
        return self.torque_constant * self.peak_current


@dataclass(frozen=True)
class TransmissionParams:
    """Lead screw and what it carries.

    lead [m/rev]; load_mass: translating mass [kg]; coupling_stiffness: nut/structure compliance
    between screw side and load [N/m]; coupling_damping [N s/m]; load_viscous: load to guide
    [N s/m]. Optional torsion mode: screw_inertia [kg m^2] split off the rotor by a shaft of
    torsional stiffness torsion_stiffness [N m/rad] (0 disables it) and torsion_damping
    [N m s/rad].
    """

    lead: float
    load_mass: float
    coupling_stiffness: float
    coupling_damping: float = 0.0
    load_viscous: float = 0.0
    screw_inertia: float = 0.0
    torsion_stiffness: float = 0.0
    torsion_damping: float = 0.0

    @property
    def radius(self) -> float:
        """Lead over 2 pi: metres of travel per radian [m/rad]."""
        return self.lead / (2.0 * math.pi)


FrictionKind = Literal["static", "lugre", "gms", "rolling", "dahl", "none"]
FrictionSite = Literal["screw", "load"]


@dataclass(frozen=True)
class RollingParams:
    """Sinc rolling friction of document 000: amplitude A0 [N, at the nut], presliding
    displacement x_s [m], viscous [N s/m]."""

    amplitude: float
    presliding_displacement: float
    viscous: float = 0.0


@dataclass(frozen=True)
class FrictionVariationParams:
    """Position dependence of the friction truth: trend (relative change over the stroke),
    spread (relative irregular variation of break-away), wavelengths [m], stroke [m]."""

    trend: float = 0.0
    spread: float = 0.0
    shortest_wavelength: float = 0.005
    longest_wavelength: float = 0.05
    stroke: tuple[float, float] = (-0.10, 0.15)


@dataclass(frozen=True)
class FrictionParams:
    """Ground-truth friction: which model, on which body, with its parameters."""

    kind: FrictionKind
    site: FrictionSite
    curve: StribeckCurve | None = None
    gms: GMSParams | None = None
    lugre: LuGreParams | None = None
    rolling: RollingParams | None = None
    variation: FrictionVariationParams = field(default_factory=FrictionVariationParams)


@dataclass(frozen=True)
class EncoderParams:
    """Motor encoder [counts/rev] and optional linear scale on the load [m per count, 0 = none]."""

    counts_per_rev: int
    linear_scale_resolution: float = 0.0


@dataclass(frozen=True)
class TachoParams:
    """Tachogenerator on the motor shaft, read by an ADC.

    gain [V s/rad] (6 V per 1000 rpm = 0.0573 V s/rad); offset [V]; ripple: peak-to-peak ripple
    as a fraction of the reading, synchronous with rotation; ripple_per_rev: ripple cycles per
    revolution; noise [V rms]; adc_range [V] (+-); adc_bits; offset_time_constant [s]: the
    drive estimates the offset against the encoder with a first-order filter of this time
    constant and removes it (002: "estimated against the encoder and filtered"); 0 = not.
    """

    gain: float
    offset: float = 0.0
    ripple: float = 0.0
    ripple_per_rev: int = 1
    noise: float = 0.0
    adc_range: float = 10.0
    adc_bits: int = 16
    offset_time_constant: float = 0.0


@dataclass(frozen=True)
class RippleHarmonic:
    """One torque-ripple component: `per_rev` cycles per motor revolution, amplitude, phase [rad].

    Commutation ripple is relative (a fraction of the produced torque), slot (cogging) ripple
    absolute [N m].
    """

    per_rev: int
    amplitude: float
    phase: float = 0.0


@dataclass(frozen=True)
class RippleParams:
    commutation: tuple[RippleHarmonic, ...] = ()
    slot: tuple[RippleHarmonic, ...] = ()


@dataclass(frozen=True)
class TimingParams:
    """Cycle timing flaws: substeps per drive cycle; command latency [s] from SYNC to the new
    torque taking effect; sampling jitter [s, standard deviation] of the sensor sampling instant;
    both bounded by the cycle."""

    substeps: int = 8
    latency: float = 0.0
    jitter: float = 0.0


@dataclass(frozen=True)
class AxisParams:
    """Everything an emulated axis is built from."""

    name: str
    description: str
    cycle_rate: float
    motor: MotorParams
    transmission: TransmissionParams
    friction: FrictionParams
    encoder: EncoderParams
    tacho: TachoParams | None
    ripple: RippleParams
    timing: TimingParams
    velocity_source: Literal["tacho", "encoder"] = "encoder"
