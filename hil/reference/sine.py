"""A sine position reference that starts at rest (000: 10 mm amplitude, 1 and 5 m/min peak feed).

x(t) = offset + A (1 - cos(w t)),  v(t) = A w sin(w t),  a(t) = A w^2 cos(w t),  w = v_peak / A

The (1 - cos) form starts at ``offset`` with zero velocity, so position and velocity are
continuous at t = 0 and the acceleration is defined everywhere (it steps from 0 to A w^2 at
t = 0, as any sine that starts from rest without a ramp must). The position stays within
[offset, offset + 2 A]; the velocity reverses at every half period, at |a| = A w^2.
000 (``000_5904ac4999d16f6e.txt``, section 4): A = 10 mm, v_peak = 1 m/min (1/60 m/s) and
5 m/min (1/12 m/s).
"""

from __future__ import annotations

import math

from hil.reference.base import Reference, ReferenceSample
from kernel.errors import ConfigError
from kernel.params import check_number

_OWNER = "SineReference"


class SineReference(Reference):
    """x = offset + A (1 - cos(w t)) with w = peak_velocity / amplitude.

    :param amplitude: A [m] (> 0); the stroke is 2 A.
    :param peak_velocity: A w [m/s] (> 0).
    :param cycles: number of periods (> 0), or
    :param duration: the length [s] (> 0); give exactly one of ``cycles`` and ``duration``.
    :param offset: the start position [m].

    After ``duration`` the reference holds its last position at rest; that is continuous in
    velocity only when the reference ends at a velocity zero, i.e. for whole or half cycles.
    """

    __slots__ = ("_duration", "_w", "amplitude", "offset", "peak_velocity")

    def __init__(
        self,
        amplitude: float,
        peak_velocity: float,
        cycles: float | None = None,
        duration: float | None = None,
        offset: float = 0.0,
    ) -> None:
        self.amplitude = check_number(_OWNER, "amplitude", amplitude, "m", above=0.0)
        self.peak_velocity = check_number(_OWNER, "peak_velocity", peak_velocity, "m/s", above=0.0)
        self.offset = check_number(_OWNER, "offset", offset, "m")
        self._w = self.peak_velocity / self.amplitude
        if (cycles is None) == (duration is None):
            raise ConfigError(
                _OWNER,
                "cycles",
                "exactly one of 'cycles' and 'duration', got "
                + ("both" if cycles is not None else "neither"),
            )
        if cycles is not None:
            n = check_number(_OWNER, "cycles", cycles, "", above=0.0)
            self._duration = n * self.period
        else:
            self._duration = check_number(_OWNER, "duration", duration, "s", above=0.0)

    @property
    def angular_frequency(self) -> float:
        """w [rad/s]."""
        return self._w

    @property
    def period(self) -> float:
        """2 pi / w [s]."""
        return 2.0 * math.pi / self._w

    @property
    def peak_acceleration(self) -> float:
        """A w^2 [m/s^2]."""
        return self.amplitude * self._w * self._w

    @property
    def duration(self) -> float:
        return self._duration

    def largest_acceleration(self, step: float) -> float:
        """A w^2 [m/s^2] (at t = 0), whatever ``step``."""
        return self.peak_acceleration

    def sample(self, t: float) -> ReferenceSample:
        """The reference at ``t`` [s]; at rest at ``offset`` before 0, held after ``duration``."""
        if t < 0.0:
            return ReferenceSample(t, self.offset, 0.0, 0.0)
        if t > self._duration:
            end = self.sample(self._duration)
            return ReferenceSample(t, end.position, 0.0, 0.0)
        w = self._w
        amp = self.amplitude
        c = math.cos(w * t)
        return ReferenceSample(
            t, self.offset + amp * (1.0 - c), amp * w * math.sin(w * t), amp * w * w * c
        )
