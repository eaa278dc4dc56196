"""What the drive node needs from an emulated axis, and what an axis reports.

The drive node (CiA 402 side) talks to its plant only through :class:`EmulatedAxis`. All values
are SI except ``position_counts``, which is the raw encoder reading the drive reports: the
conversion to CiA 402 units (counts, per-mille torque) happens in ``protocols.units``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from protocols.truth import AxisTruth


@dataclass(frozen=True)
class AxisFeedback:
    """What the drive's sensors say at the end of a cycle.

    position_counts: motor encoder reading [counts] (multi-turn, signed);
    velocity: measured motor velocity [rad/s] (tacho or encoder-derived, with its flaws);
    torque: actual motor torque produced by the amplifier [N m] (after current saturation).
    load_position: load-side position from a linear scale [m], or None when the axis has none.
    """

    position_counts: int
    velocity: float
    torque: float
    load_position: float | None = None


class EmulatedAxis(Protocol):
    """One emulated axis, stepped once per drive cycle by the drive node."""

    @property
    def counts_per_rev(self) -> int:
        """Motor encoder resolution [counts/rev]."""
        ...

    @property
    def lead(self) -> float:
        """Screw lead [m/rev]: the drive's feed constant 0x6092."""
        ...

    @property
    def rated_torque(self) -> float:
        """Rated motor torque [N m]: the reference of CiA 402 per-mille torque values."""
        ...

    @property
    def max_torque(self) -> float:
        """Largest torque the amplifier can produce [N m] (peak current times Kt)."""
        ...

    @property
    def inertia(self) -> float:
        """Inertia the motor moves [kg m^2]: rotor, screw and load reflected through the lead
        (what a drive's autotuning finds; its own stop ramps are tuned to it)."""
        ...

    def command_torque(self, torque: float) -> None:
        """Set the torque command [N m] that takes effect (after latency) in the next cycle."""
        ...

    def advance(self, period: float) -> None:
        """Advance the plant by one drive cycle of nominal length ``period`` [s]."""
        ...

    def prepare(self, period: float) -> None:
        """Optionally advance, now, the part of the coming cycle of ``period`` [s] that does
        not depend on the next torque command (the time before the command latency); the
        next :meth:`advance` then finishes a cycle of that period, and :meth:`truth` still
        reports the end of the last cycle. Doing nothing is correct."""
        ...

    def feedback(self) -> AxisFeedback:
        """Sensor readings sampled in the last cycle."""
        ...

    def truth(self) -> AxisTruth:
        """Ground truth at the end of the last cycle."""
        ...
