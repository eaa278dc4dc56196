"""Piecewise references of velocity holds joined by raised-cosine acceleration bumps.

A transition from velocity v0 to v1 over T [s] has the acceleration of a raised cosine
(sine squared), with u = tau / T in [0, 1] and dv = v1 - v0:

    a = A sin^2(pi u),                      A = 2 dv / T (its peak, at u = 1/2)
    v = v0 + dv g(u),                       g(u) = u - sin(2 pi u) / (2 pi)
    x = x0 + v0 tau + dv T h(u),            h(u) = u^2 / 2 - sin^2(pi u) / (2 pi^2)

so position, velocity and acceleration are exact closed forms; the acceleration and the jerk
(A pi / T sin(2 pi u), at most pi |A| / T) are 0 at both ends, and a profile of holds and bumps
is continuous in x, v, a and the jerk. The velocity of a bump is monotonic, so |v| never exceeds
the larger of |v0| and |v1|. A bump at peak acceleration A_max takes T = 2 |dv| / A_max and
travels T (v0 + v1) / 2.

A ``constant`` segment is instead a ramp at constant acceleration A = dv / T (a trapezoidal
velocity profile: the acceleration steps at its ends), T = |dv| / A_max, x = x0 + v0 tau +
A tau^2 / 2: what a stop "with the velocity going straight to zero and out again" is.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable
from dataclasses import dataclass

from hil.reference.base import Reference, ReferenceSample

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class Segment:
    """A hold (``peak_acceleration`` 0, ``velocity`` = ``end_velocity``) or a bump from
    ``start`` [s] over ``duration`` [s], from ``position`` [m] and ``velocity`` [m/s] to
    ``end_velocity`` [m/s], its peak acceleration ``peak_acceleration`` [m/s^2] (signed)."""

    start: float
    duration: float
    position: float
    velocity: float
    end_velocity: float
    peak_acceleration: float
    constant: bool = False
    """A ramp at constant acceleration instead of a raised-cosine bump."""

    @property
    def end(self) -> float:
        """start + duration [s]."""
        return self.start + self.duration

    @property
    def end_position(self) -> float:
        """The position at the end [m]: position + duration (velocity + end_velocity) / 2."""
        return self.position + 0.5 * self.duration * (self.velocity + self.end_velocity)

    def evaluate(self, tau: float) -> tuple[float, float, float]:
        """(x [m], v [m/s], a [m/s^2]) at ``tau`` [s] after the start (0 <= tau <= duration)."""
        v0 = self.velocity
        if self.peak_acceleration == 0.0:
            return self.position + v0 * tau, v0, 0.0
        u = min(max(tau / self.duration, 0.0), 1.0)
        if self.constant:
            tau = u * self.duration
            v = (1.0 - u) * v0 + u * self.end_velocity
            x = self.position + v0 * tau + 0.5 * self.peak_acceleration * tau * tau
            return x, v, self.peak_acceleration
        s = math.sin(math.pi * u)
        g = min(max(u - math.sin(_TWO_PI * u) / _TWO_PI, 0.0), 1.0)
        h = 0.5 * u * u - s * s / (2.0 * math.pi * math.pi)
        dv = self.end_velocity - v0
        # the convex combination keeps |v| <= max(|v0|, |v1|) in floating point too
        v = (1.0 - g) * v0 + g * self.end_velocity
        x = self.position + v0 * tau + dv * self.duration * h
        return x, v, self.peak_acceleration * s * s

    def crossing(self) -> float:
        """The time [s] at which a bump between velocities of opposite signs passes v = 0."""
        v0, v1 = self.velocity, self.end_velocity
        if not v0 * v1 < 0.0:
            raise ValueError("no zero crossing inside this segment")
        target = -v0 / (v1 - v0)  # g(u) = target; g is increasing on [0, 1]
        if self.constant:  # g(u) = u
            return self.start + target * self.duration
        lo, hi = 0.0, 1.0
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            if mid - math.sin(_TWO_PI * mid) / _TWO_PI < target:
                lo = mid
            else:
                hi = mid
        return self.start + 0.5 * (lo + hi) * self.duration


@dataclass(frozen=True, slots=True)
class ZeroVelocity:
    """Where the velocity is 0 between two motions: from ``start`` to ``end`` [s] (equal for a
    crossing or a stop without a dwell), coming from the velocity sign ``origin`` and going on
    with the sign ``heading`` (each +1 or -1)."""

    start: float
    end: float
    origin: int
    heading: int

    @property
    def reversal(self) -> bool:
        """True when the motion changes direction (P2N, N2P), False for a stop (P2P, N2N)."""
        return self.origin != self.heading


def build_segments(
    steps: Iterable[tuple[float, float, float]], offset: float, *, constant: bool = False
) -> tuple[Segment, ...]:
    """Segments from rest at ``offset`` [m] at t = 0, one per step (duration [s], end velocity
    [m/s], peak acceleration magnitude [m/s^2]): a step whose end velocity equals the current
    one is a hold of that duration (the acceleration is ignored); otherwise a bump whose duration
    follows from the acceleration (the given duration is ignored, pass 0). Zero-length holds are
    left out. End velocities are taken as given, so no rounding accumulates in them. With
    ``constant`` the changes are ramps at constant acceleration instead of bumps."""
    segments: list[Segment] = []
    t, x, v = 0.0, offset, 0.0
    for duration, v_end, acc in steps:
        if v_end == v:
            if duration <= 0.0:
                continue
            seg = Segment(t, duration, x, v, v, 0.0)
        else:
            dv = v_end - v
            duration = (1.0 if constant else 2.0) * abs(dv) / acc
            seg = Segment(t, duration, x, v, v_end, math.copysign(acc, dv), constant)
        segments.append(seg)
        t, x, v = seg.end, seg.end_position, v_end
    return tuple(segments)


def zero_velocity_events(segments: Iterable[Segment]) -> tuple[ZeroVelocity, ...]:
    """Every passage through v = 0 between two motions (not the start from rest nor the end
    at rest): crossings inside a bump, and stops (a bump to 0, holds at 0, a bump away)."""
    events: list[ZeroVelocity] = []
    sign = 0  # sign of the last non-zero velocity (0: from rest)
    at_zero_since = 0.0
    for seg in segments:
        v0, v1 = seg.velocity, seg.end_velocity
        if v0 == 0.0 and v1 != 0.0:
            heading = 1 if v1 > 0.0 else -1
            if sign != 0:
                events.append(ZeroVelocity(at_zero_since, seg.start, sign, heading))
            sign = heading
        elif v0 != 0.0 and v1 == 0.0:
            at_zero_since = seg.end
            sign = 1 if v0 > 0.0 else -1
        elif v0 * v1 < 0.0:
            t = seg.crossing()
            heading = 1 if v1 > 0.0 else -1
            events.append(ZeroVelocity(t, t, -heading, heading))
            sign = heading
    return tuple(events)


class SmoothProfile(Reference):
    """A reference made of :class:`Segment` pieces, at rest before 0 and after the last one."""

    __slots__ = ("_duration", "_end", "_segments", "_starts", "_zero_velocity", "offset")

    def __init__(self, segments: tuple[Segment, ...], offset: float) -> None:
        self.offset = offset
        self._segments = segments
        self._starts = [s.start for s in segments]
        self._duration = segments[-1].end if segments else 0.0
        self._end = segments[-1].end_position if segments else offset
        self._zero_velocity = zero_velocity_events(segments)

    @property
    def duration(self) -> float:
        return self._duration

    @property
    def segments(self) -> tuple[Segment, ...]:
        """The holds and bumps in time order."""
        return self._segments

    @property
    def zero_velocity(self) -> tuple[ZeroVelocity, ...]:
        """The reversals and stops between motions, in time order."""
        return self._zero_velocity

    @property
    def end_position(self) -> float:
        """The position at rest after the last segment [m]."""
        return self._end

    def sample(self, t: float) -> ReferenceSample:
        """The reference at ``t`` [s]; at rest at ``offset`` before 0, at the end position from
        ``duration`` on."""
        if t < 0.0:
            return ReferenceSample(t, self.offset, 0.0, 0.0)
        if t >= self._duration:
            return ReferenceSample(t, self._end, 0.0, 0.0)
        seg = self._segments[bisect.bisect_right(self._starts, t) - 1]
        x, v, a = seg.evaluate(t - seg.start)
        return ReferenceSample(t, x, v, a)
