"""The 002 reference: velocity reversals at constant acceleration (HapticMaster z axis).

002 (``002_2710334cebe54b16.txt``) section 7.1 says that every compensator trial used the same
reference, "a trajectory which generates a velocity reversal with constant acceleration and which
has a maximum velocity that corresponds to gentle use of the HapticMaster" (figure 7.1). The
extracted text keeps only the figure's axes: time 0..12 s, position -0.2..0 m, velocity
-0.1..0.1 m/s, acceleration -0.1..0.1 m/s^2; section 7.3 tunes the one-sided arctan slope on
this reference at an acceleration of 0.1 m/s^2 ("after tuning the slope for [a] = 0.1 m/s2"), and
the FRF of section 4.2 runs at 0.1 m/s. The curves themselves are lost in the text, so this
module builds the simplest shape that meets all of these numbers at once:

=========  ==============  ============================================  ============
phase      duration [s]    acceleration                                  velocity
=========  ==============  ============================================  ============
start      v/a       = 1   -a                                            0 -> -v
cruise     T_c       = 1   0                                             -v
reversal   2 v/a     = 2   +a (velocity crosses zero at the bottom)      -v -> +v
cruise     T_c       = 1   0                                             +v
reversal   2 v/a     = 2   -a (velocity crosses zero at the top)         +v -> -v
...        (the stroke is repeated ``cycles`` times)
stop       v/a       = 1   -a                                            +v -> 0
=========  ==============  ============================================  ============

with v = 0.1 m/s (peak velocity), a = 0.1 m/s^2 and the stroke s = 0.2 m, so that
T_c = (s - v^2/a) / v = 1 s and the duration is cycles (2 T_c + 4 v/a) = 12 s for two cycles.
It starts and ends at rest at the top (x = 0), goes down to exactly -0.2 m at each bottom
reversal and back up to exactly 0 at each top reversal: three reversals at constant acceleration
(t = 3, 6 and 9 s), alternately negative-to-positive (N2P) and positive-to-negative (P2N).
Acceleration is piecewise constant, velocity continuous (piecewise linear), position C1
(piecewise quadratic).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

from hil.reference.base import Reference, ReferenceSample
from kernel.errors import ConfigError
from kernel.params import check_integer, check_number

_OWNER = "ReversalTrajectory"


@dataclass(frozen=True, slots=True)
class Phase:
    """One constant-acceleration piece: from ``start`` to ``end`` [s] at ``acceleration``
    [m/s^2], starting at ``position`` [m] with ``velocity`` [m/s]."""

    start: float
    end: float
    acceleration: float
    position: float
    velocity: float


class ReversalTrajectory(Reference):
    """Down-and-up strokes with velocity reversals at constant acceleration (002 figure 7.1).

    :param peak_velocity: cruise speed v [m/s] (> 0), 002: 0.1 m/s.
    :param acceleration: magnitude a [m/s^2] of every ramp and reversal (> 0), 002: 0.1 m/s^2.
    :param stroke: depth s [m] from the top to the bottom reversal (>= v^2/a, the distance the
        ramps alone travel), 002: 0.2 m.
    :param cycles: number of down-and-up strokes (integer >= 1); 2 gives 002's 12 s.
    :param top: position of the top [m] (start, end and top reversals), 002: 0 m.

    See the module docstring for the shape and where it comes from.
    """

    __slots__ = (
        "_duration",
        "_phases",
        "_reversals",
        "_starts",
        "acceleration",
        "cruise_time",
        "cycles",
        "peak_velocity",
        "stroke",
        "top",
    )

    def __init__(
        self,
        peak_velocity: float = 0.1,
        acceleration: float = 0.1,
        stroke: float = 0.2,
        cycles: int = 2,
        top: float = 0.0,
    ) -> None:
        v = check_number(_OWNER, "peak_velocity", peak_velocity, "m/s", above=0.0)
        a = check_number(_OWNER, "acceleration", acceleration, "m/s^2", above=0.0)
        s = check_number(_OWNER, "stroke", stroke, "m", above=0.0)
        n = check_integer(_OWNER, "cycles", cycles, at_least=1)
        x_top = check_number(_OWNER, "top", top, "m")
        ramp_distance = v * v / a
        if s < ramp_distance * (1.0 - 1e-12):  # (equal within rounding: no cruise)
            raise ConfigError(
                _OWNER,
                "stroke",
                f"a number >= peak_velocity^2/acceleration = {ramp_distance:g} m "
                f"(the distance of the ramps alone), got {stroke!r}",
            )
        self.peak_velocity = v
        self.acceleration = a
        self.stroke = s
        self.cycles = n
        self.top = x_top
        self.cruise_time = max(0.0, (s - ramp_distance) / v)
        t_ramp = v / a
        # (acceleration, duration, velocity at the end): the end velocities are set exactly so
        # that no rounding accumulates over the phases
        pieces: list[tuple[float, float, float]] = [(-a, t_ramp, -v), (0.0, self.cruise_time, -v)]
        for k in range(n):
            pieces += [(a, 2.0 * t_ramp, v), (0.0, self.cruise_time, v)]
            if k < n - 1:
                pieces += [(-a, 2.0 * t_ramp, -v), (0.0, self.cruise_time, -v)]
        pieces.append((-a, t_ramp, 0.0))
        phases: list[Phase] = []
        reversals: list[float] = []
        t, x, vel = 0.0, x_top, 0.0
        for acc, dur, v_end in pieces:
            if dur <= 0.0:
                continue  # no cruise when the stroke equals the ramp distance
            phases.append(Phase(t, t + dur, acc, x, vel))
            if vel * v_end < 0.0:
                reversals.append(t + t_ramp)
            x += vel * dur + 0.5 * acc * dur * dur
            t += dur
            vel = v_end
        self._phases = tuple(phases)
        self._starts = [p.start for p in phases]
        self._reversals = tuple(reversals)
        self._duration = t

    @property
    def duration(self) -> float:
        """cycles (2 T_c + 4 v/a) [s]: 12 s with 002's numbers."""
        return self._duration

    def largest_acceleration(self, step: float) -> float:
        """a [m/s^2]: every ramp and reversal's, whatever ``step``."""
        return self.acceleration

    @property
    def phases(self) -> tuple[Phase, ...]:
        """The constant-acceleration pieces in time order."""
        return self._phases

    @property
    def reversal_times(self) -> tuple[float, ...]:
        """Times [s] at which the velocity changes sign (at constant acceleration +/- a)."""
        return self._reversals

    @property
    def bottom(self) -> float:
        """The lowest position [m], top - stroke, reached at the N2P reversals."""
        return self.top - self.stroke

    def sample(self, t: float) -> ReferenceSample:
        """The reference at ``t`` [s]; at rest at ``top`` before 0 and from ``duration`` on."""
        if not 0.0 <= t < self._duration:
            return ReferenceSample(t, self.top, 0.0, 0.0)
        p = self._phases[bisect.bisect_right(self._starts, t) - 1]
        dt = t - p.start
        acc = p.acceleration
        return ReferenceSample(
            t, p.position + (p.velocity + 0.5 * acc * dt) * dt, p.velocity + acc * dt, acc
        )
