"""000's sinc-function compensator for a ball-screw stage (section 3.2, eq. 5-8).

Feedforward on the reference (position r, velocity v, acceleration a). The
:class:`~hil.reference.patterns.PatternClassifier` labels each zero-velocity region; the
zero-velocity point r0 is the region's sample of least speed. Moving in direction d (the
pattern's heading) with x = d (r - r0) and s = :func:`~friction.sinc.sinc_shape`:

- reversal (P2N, N2P), eq. 5:  u = d A0 (2 s(x; xs) - 1): from the old level -d A0 to d A0
  over the presliding length xs;
- restart in the same direction (P2P, N2N), eq. 6-8: T_b is the torque the drive was asked
  for (the previous total command) when the acceleration starts; with T' = d T_b the released
  displacement delta solves eq. 6 (Newton, :func:`~friction.sinc.released_displacement`)
  and u = d (A0 + (A0 - T') b(x)) with b = s(x; delta) below delta, then the slow return of
  eq. 8, sinc(pi sqrt((x - delta) / xm)), down to 0 at x - delta = xm and 0 beyond (the next
  lobes of sinc are not used);
- the first motion from rest (000 does not say): u = d A0 s(x; xs), from 0 to A0.

A T' at or above A0 releases nothing (b = 0); at or below -A0 the whole xs is released.
``viscous`` [N s/m] adds Fv v (0 by default: 000's compensator is the rolling term alone).
Parameters are in the bench's force units: A0 [N] at the nut (000's 2.431 N m is 1273 N on
its 12 mm lead).
"""

from __future__ import annotations

import math
from enum import Enum, auto

from friction.sinc import released_displacement, sinc, sinc_shape
from hil.compensation.base import Compensator
from hil.reference.base import ReferenceSample
from hil.reference.patterns import PatternClassifier, VelocityPattern
from kernel.errors import ModelError

_PI = math.pi
_SQRT = math.sqrt


class _Branch(Enum):
    REST = auto()  # no motion yet
    VIRGIN = auto()  # the first motion from rest
    REVERSAL = auto()  # P2N / N2P
    RESTART = auto()  # P2P / N2N


class SincCompensator(Compensator):
    """000's compensator (see the module docstring).

    :param amplitude: A0 [N] > 0, the Coulomb level of the rolling friction.
    :param presliding_displacement: xs [m] > 0 (000: 10 um).
    :param epsilon: half-width [m/s] > 0 of the zero-velocity region (larger than the
        velocity change of one cycle).
    :param decay_displacement: xm [m] > 0 of eq. 8, the travel over which the restart's extra
        force returns to zero.
    :param viscous: Fv [N s/m] >= 0.
    """

    def __init__(
        self,
        amplitude: float,
        presliding_displacement: float,
        epsilon: float,
        decay_displacement: float,
        viscous: float = 0.0,
    ) -> None:
        for name, value in (
            ("amplitude", amplitude),
            ("presliding_displacement", presliding_displacement),
            ("decay_displacement", decay_displacement),
        ):
            if not (value > 0.0 and math.isfinite(value)):
                raise ModelError(f"SincCompensator: {name} must be finite and > 0, got {value!r}")
        if not (viscous >= 0.0 and math.isfinite(viscous)):
            raise ModelError(f"SincCompensator: viscous must be finite and >= 0, got {viscous!r}")
        self.amplitude = float(amplitude)
        self.xs = float(presliding_displacement)
        self.xm = float(decay_displacement)
        self.viscous = float(viscous)
        self.classifier = PatternClassifier(epsilon)
        self.reset()

    def widen_epsilon(self, minimum: float) -> None:
        """Make the classifier's zero-velocity half-width at least ``minimum`` [m/s] (the
        reference's: a region narrower than one cycle's velocity change can be stepped over,
        and the compensator would never switch)."""
        if minimum > self.classifier.epsilon:
            self.classifier = PatternClassifier(minimum)
        self.reset()

    def reset(self) -> None:
        self.classifier.reset()
        self._branch = _Branch.REST
        self._direction = 0
        self._zero_point = 0.0  # r0 [m]
        self._least_speed = math.inf  # |v| at r0 in the current region [m/s]
        self._pattern: VelocityPattern | None = None
        self._delta = self.xs  # released displacement of a restart [m]
        self._extra = 0.0  # A0 - T' of a restart [N]

    @property
    def pattern(self) -> VelocityPattern | None:
        """The pattern of the last zero-velocity region (None before the first)."""
        return self._pattern

    def step(self, ref: ReferenceSample, effort: float, command: float) -> float:
        r, v = ref.position, ref.velocity
        pattern = self.classifier.update(v, ref.acceleration)
        if pattern is None:
            self._least_speed = math.inf  # outside a region: the next one starts afresh
            if self._branch is _Branch.REST:
                if v == 0.0:
                    self._zero_point = r
                else:
                    self._branch = _Branch.VIRGIN
                    self._direction = 1 if v > 0.0 else -1
        else:
            if abs(v) <= self._least_speed:
                self._least_speed = abs(v)
                self._zero_point = r
            if pattern is not self._pattern:
                self._enter(pattern, command)
        return self._force(r) + self.viscous * v

    def _enter(self, pattern: VelocityPattern, command: float) -> None:
        self._pattern = pattern
        self._direction = pattern.heading
        if pattern.reversal:
            self._branch = _Branch.REVERSAL
            return
        self._branch = _Branch.RESTART
        a0 = self.amplitude
        held = pattern.heading * command  # T', the torque in the direction of motion
        if held >= a0:
            self._extra, self._delta = 0.0, self.xs
            return
        held = max(held, -a0 * (1.0 - 1e-12))
        self._extra = a0 - held
        self._delta = released_displacement(held, a0, self.xs)

    def _force(self, r: float) -> float:
        branch, d, a0 = self._branch, self._direction, self.amplitude
        if branch is _Branch.REST:
            return 0.0
        x = d * (r - self._zero_point)
        if branch is _Branch.VIRGIN:
            return d * a0 * sinc_shape(x, self.xs)
        if branch is _Branch.REVERSAL:
            return d * a0 * (2.0 * sinc_shape(x, self.xs) - 1.0)
        return d * (a0 + self._extra * self.restart_shape(x))

    def restart_shape(self, x: float) -> float:
        """b(x) of eq. 8 [-] for the current restart: 0 for x <= 0, s(x; delta) up to delta,
        then sinc(pi sqrt((x - delta) / xm)) down to 0 at x = delta + xm, 0 beyond."""
        delta = self._delta
        if x < delta:
            return sinc_shape(x, delta)
        beyond = x - delta
        if beyond >= self.xm:
            return 0.0
        return sinc(_PI * _SQRT(beyond / self.xm))
