"""Position references with velocity and acceleration, for a controller that needs a_ref.

A reference is a pure function of time: :meth:`Reference.sample` may be called in any order and
as often as wanted. Units are SI: s, m, m/s, m/s^2.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ReferenceSample:
    """The reference at time ``t`` [s]: ``position`` [m], ``velocity`` [m/s] and
    ``acceleration`` [m/s^2]."""

    t: float
    position: float
    velocity: float
    acceleration: float


class Reference(ABC):
    """A position reference on ``0 <= t <= duration``.

    Outside that interval every reference holds its end position at rest (velocity and
    acceleration 0), so a runner that overshoots by a cycle gets a still target.
    """

    @property
    @abstractmethod
    def duration(self) -> float:
        """Length of the reference [s]."""

    @abstractmethod
    def sample(self, t: float) -> ReferenceSample:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at time ``t`` [s]."""

    def largest_acceleration(self, step: float) -> float:
        """The largest |acceleration| [m/s^2] on ``0 <= t <= duration``, from the samples every
        ``step`` [s] > 0 (a controller's cycle) and at ``duration``; the references that know it
        exactly return that instead."""
        count = math.ceil(self.duration / step)
        peak = abs(self.sample(self.duration).acceleration)
        for k in range(count):
            peak = max(peak, abs(self.sample(k * step).acceleration))
        return peak
