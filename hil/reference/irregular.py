"""A seeded smooth random reference with reversals and non-reversal stops (000 figure 15).

000 (``000_5904ac4999d16f6e.txt``, figure 15) ends its experiments on "an irregular reference";
the text keeps only the caption. This one is a random sequence of velocity plateaus joined by
raised-cosine acceleration bumps (:mod:`hil.reference.smooth`), from rest to rest:

- each plateau's velocity is drawn from {+v, 0, -v}, a moving one scaled by a factor uniform
  in [0.3, 1) (a stop is exactly 0; from rest the draw is +v or -v only), so that consecutive
  plateaus give reversals (the sign changes, directly through zero or over a stop), stops in
  the same direction (P2P, N2N) and plain speed changes;
- each bump's peak acceleration is uniform in [0.5, 1) times ``acceleration``, the bump lasting
  2 |dv| / peak; each plateau is held for a time uniform in [min_hold, max_hold);
- the first four plateaus are forced to contain one stop and one reversal: s, 0, s, -s or
  s, -s, 0, -s (s = +-1 and the order drawn), so every seed has both; the duration must leave
  room for them in the worst case, 22 v / a + 4 max_hold;
- plateaus are added while there is room for the next one and a brake to rest from it at
  ``acceleration``; the reference then brakes and rests until ``duration``.

So |v| <= peak_velocity and |a| <= acceleration everywhere, and x, v, a and the jerk are
continuous. The draws come from :class:`random.Random` seeded with ``seed`` through
``random()`` only, whose sequence Python keeps across versions: the same seed gives the same
reference, independent of a trial's plant seed.
"""

from __future__ import annotations

import random

from hil.reference.smooth import SmoothProfile, build_segments
from kernel.errors import ConfigError
from kernel.params import check_integer, check_number

_OWNER = "IrregularReference"

SPEED_FACTOR = (0.3, 1.0)
"""Range of a moving plateau's |v| / peak_velocity."""
ACCELERATION_FACTOR = (0.5, 1.0)
"""Range of a bump's peak |a| / acceleration."""


def minimum_duration(peak_velocity: float, acceleration: float, max_hold: float) -> float:
    """The shortest ``duration`` [s] that always fits the forced stop and reversal: five
    velocity changes of at most v, v, v, 2 v and v at half the acceleration, four holds and a
    brake from v: 22 v / a + 4 max_hold."""
    return 22.0 * peak_velocity / acceleration + 4.0 * max_hold


class IrregularReference(SmoothProfile):
    """A random smooth profile of ``duration`` s from ``seed`` (see the module docstring).

    :param duration: length [s] (>= :func:`minimum_duration`).
    :param peak_velocity: bound v on |v| [m/s] (> 0).
    :param acceleration: bound a on |a| [m/s^2] (> 0).
    :param seed: the reference's own seed (integer >= 0).
    :param min_hold: shortest plateau [s] (>= 0).
    :param max_hold: longest plateau [s] (> 0, >= min_hold).
    :param offset: the start position [m].
    """

    __slots__ = ("acceleration", "max_hold", "min_hold", "peak_velocity", "seed")

    def __init__(
        self,
        duration: float,
        peak_velocity: float,
        acceleration: float,
        seed: int = 0,
        min_hold: float = 0.05,
        max_hold: float = 0.5,
        offset: float = 0.0,
    ) -> None:
        v = check_number(_OWNER, "peak_velocity", peak_velocity, "m/s", above=0.0)
        a = check_number(_OWNER, "acceleration", acceleration, "m/s^2", above=0.0)
        self.seed = check_integer(_OWNER, "seed", seed, at_least=0)
        lo = check_number(_OWNER, "min_hold", min_hold, "s", at_least=0.0)
        hi = check_number(_OWNER, "max_hold", max_hold, "s", above=0.0)
        if hi < lo:
            raise ConfigError(
                _OWNER, "max_hold", f"a number >= min_hold = {lo:g} s, got {max_hold!r}"
            )
        shortest = minimum_duration(v, a, hi)
        total = check_number(_OWNER, "duration", duration, "s", above=0.0)
        if total < shortest:
            raise ConfigError(
                _OWNER,
                "duration",
                f"a number >= 22 peak_velocity/acceleration + 4 max_hold = {shortest:g} s "
                f"(room for the forced stop and reversal), got {duration!r}",
            )
        x0 = check_number(_OWNER, "offset", offset, "m")
        self.peak_velocity, self.acceleration = v, a
        self.min_hold, self.max_hold = lo, hi
        steps = _steps(random.Random(self.seed), total, v, a, lo, hi)
        super().__init__(build_segments(steps, x0), x0)
        self._duration = total


def _steps(
    rng: random.Random, duration: float, v: float, a: float, lo: float, hi: float
) -> list[tuple[float, float, float]]:
    """(duration, end velocity, peak acceleration) steps for :func:`build_segments`."""

    def uniform(bounds: tuple[float, float]) -> float:
        return bounds[0] + (bounds[1] - bounds[0]) * rng.random()

    sign = 1 if rng.random() < 0.5 else -1
    forced = [sign, 0, sign, -sign] if rng.random() < 0.5 else [sign, -sign, 0, -sign]
    steps: list[tuple[float, float, float]] = []
    t, v_now = 0.0, 0.0
    while True:
        if forced:
            category = forced.pop(0)
        elif v_now == 0.0:
            category = 1 if rng.random() < 0.5 else -1
        else:
            category = min(int(3.0 * rng.random()), 2) - 1
        target = category * v * uniform(SPEED_FACTOR)
        peak = a * uniform(ACCELERATION_FACTOR)
        bump = 2.0 * abs(target - v_now) / peak
        hold = uniform((lo, hi))
        if len(steps) >= 8 and t + bump + hold + 2.0 * abs(target) / a > duration:
            break  # (the eight steps of the forced plateaus always fit)
        steps += [(0.0, target, peak), (hold, target, peak)]
        t += bump
        t += hold
        v_now = target
    if v_now != 0.0:
        steps.append((0.0, 0.0, a))
        t += 2.0 * abs(v_now) / a
    steps.append((duration - t, 0.0, a))
    return steps
