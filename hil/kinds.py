"""The kinds a trial can name, with their parameters: one catalogue for the factories, the
command-line choices (``--controller``, ``--reference``, ``--compensator``) and ``hil presets``.

This module imports nothing, so the command line lists and checks the kinds before any
controller, reference or compensator is loaded. Each factory builds exactly the kinds listed
here (the tests check both ways).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

__all__ = ["COMPENSATORS", "CONTROLLERS", "REFERENCES", "KindInfo", "kind_names"]


@dataclass(frozen=True)
class KindInfo:
    """One kind: its name, its keys (required, then optional with their defaults), what it is."""

    name: str
    keys: str
    summary: str


CONTROLLERS: Final = (
    KindInfo(
        "pd", "kp [N/m], kd [N s/m], derivative_filter_hz [Hz]; prewarp_hz (none)",
        "PD with a first-order derivative filter",
    ),
    KindInfo(
        "pid", "kp, ki [N/(m s)], kd, derivative_filter_hz; integral_limit [N] (inf), prewarp_hz, "
        "amplifier_gain [N/V] (1: gains in N; else in V, 001's)",
        "PID with a derivative filter and a clamped integrator",
    ),
    KindInfo(
        "hapticmaster-pd", "k [N/m]; f_zero (8 Hz), f_pole (500 Hz), prewarp_hz, derivative "
        "('position' or 'tacho')",
        "002's lead controller",
    ),
    KindInfo(
        "hapticmaster-pid", "k [N/m]; f_zero (8 Hz), f_pole (500 Hz), f_int (5 Hz), "
        "integral_limit (inf), prewarp_hz, derivative",
        "002's lead controller with integral action",
    ),
    KindInfo(
        "pid-bandwidth", "bandwidth_hz [Hz], mass [kg]; viscous (0 N s/m), damping (0.7), "
        "derivative_filter_hz (10 bandwidths, at most 0.4 / h), integral_limit (inf)",
        "a PID designed for the rigid body m x'' + b x' = u to a closed-loop bandwidth (000)",
    ),
    KindInfo("open-loop", "-", "no feedback (C = 0): identification's open-loop forces"),
)  # fmt: skip
"""Feedback controllers (:func:`hil.control.factory.build_controller`)."""

REFERENCES: Final = (
    KindInfo(
        "reversal", "peak_velocity (0.1 m/s), acceleration (0.1 m/s^2), stroke (0.2 m), "
        "cycles (2), top (0 m)",
        "002's constant-acceleration reversal",
    ),
    KindInfo(
        "sine", "amplitude [m], peak_velocity [m/s], exactly one of cycles, duration [s]; "
        "offset (0 m)",
        "a sine (000's 1 and 5 m/min tests)",
    ),
    KindInfo(
        "csv", "path (relative to the trial file); ends ('clamped' or 'natural')",
        "a user's position profile, C2 cubic spline",
    ),
    KindInfo(
        "stops", "peak_velocity [m/s], acceleration [m/s^2]; direction ('positive': P2P, "
        "'negative': N2N), cruise [s] (a 10 mm run), dwell (0 s), stops (1), offset (0 m), "
        "shape ('raised-cosine' or 'constant')",
        "000's stops without a velocity reversal",
    ),
    KindInfo(
        "irregular", "duration [s], peak_velocity [m/s], acceleration [m/s^2]; seed (0), "
        "min_hold (0.05 s), max_hold (0.5 s), offset (0 m)",
        "000's irregular motion, random velocity levels",
    ),
    KindInfo(
        "circle", "radius [m], feed [m/s]; revolutions (1), start_angle_deg (0), ramp (0 s); "
        "two axes: X cosine, Y sine",
        "001's circle at a constant feed, smooth start and stop",
    ),
    KindInfo(
        "constant-velocity", "velocities [m/s], stroke [low, high] m; acceleration (2 m/s^2), "
        "settle_time (0.25 s), settle_distance (1 mm), measure_time (0.5 s), "
        "measure_distance (0.3 mm), map_velocity (0: none), offset (0 m)",
        "002 5.1's constant-velocity runs up and down, and a run over the stroke",
    ),
    KindInfo(
        "positions", "positions [m], rest [s]; velocity (0.02 m/s), acceleration (0.5 m/s^2), "
        "offset (0 m)",
        "rests at positions joined by runs (002 5.2's break-away ramps)",
    ),
)  # fmt: skip
"""Position references (:func:`hil.reference.factory.build_reference`)."""

_CURVE = "positive, negative (002 Table 5.1's Stribeck curve per direction)"

COMPENSATORS: Final = (
    KindInfo("none", "-", "no friction compensation"),
    KindInfo("static", _CURVE, "memoryless Stribeck model, 0 at rest"),
    KindInfo("classic", _CURVE, "002 eq. 6.3: +-Fs at rest by the effort's sign"),
    KindInfo("arctan", f"{_CURVE}, alpha [s/m]", "002 eq. 6.5"),
    KindInfo(
        "one-sided-arctan", f"{_CURVE}, alpha [s/m], release_fraction (0.98)",
        "002 section 6.2",
    ),
    KindInfo("lugre", f"{_CURVE}, lugre (sigma0 [N/m], sigma1 [N s/m])", "002 section 6.3"),
    KindInfo(
        "gms", f"{_CURVE}, gms (stiffnesses, fractions or saturation_forces, attraction, "
        "presliding_damping)",
        "generalized Maxwell-slip, 002 section 6.4",
    ),
    KindInfo(
        "gms-directional", f"{_CURVE}, gms (the + direction's elements), gms_negative (the - "
        "direction's elements)",
        "GMS with elements per direction, 002 section 8.2",
    ),
    KindInfo(
        "sinc", "amplitude [N], presliding_displacement [m]; epsilon [m/s], "
        "decay_displacement (1 mm), viscous (0 N s/m)",
        "000's sinc build-up in the zero-velocity region",
    ),
    KindInfo(
        "static+gms", f"{_CURVE} (the static part), gms with its own gms.positive / "
        "gms.negative curve",
        "001's static plus GMS feedforward",
    ),
)  # fmt: skip
"""Friction compensators (:func:`hil.compensation.factory.build_compensator`); a trial that
names only the kind takes its parameters from the plant's identified ones."""


def kind_names(kinds: tuple[KindInfo, ...]) -> tuple[str, ...]:
    """The names of ``kinds``, in the catalogue's order."""
    return tuple(k.name for k in kinds)
