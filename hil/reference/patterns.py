"""000's velocity-pattern classifier for the zero-velocity region (section 3.1, eq. 2, Fig. 8).

The acceleration sign label (eq. 2) holds its last value when the acceleration is zero:

    p_k = 1 if a_k > 0;  -1 if a_k < 0;  p_(k-1) if a_k = 0

A sample is in the zero-velocity region when |v_k| <= epsilon (a threshold larger than the
velocity change of one sample). In the region the pattern is named by where the motion came
from (the sign of the velocity before the region) and where it is heading (p_k: with v near
zero the acceleration decides the next direction):

    P2N: positive -> zero -> negative      N2P: negative -> zero -> positive
    P2P: positive -> zero -> positive      N2N: negative -> zero -> negative

A stop keeps the label it had while braking (a = 0 holds p), so a stage that brakes from
positive velocity, dwells and accelerates positive again is P2N until the acceleration turns
positive, then P2P. Outside the region, and in a region reached from rest, there is no
pattern (None).

The classifier works on the reference alone, so it lives with the references: the sinc
compensator (:mod:`hil.compensation.sinc`) steps one, and the trial's controller
(:mod:`hil.trial.controller`) steps another to record each cycle's pattern, which the analysis
reads. :func:`default_epsilon` is the threshold when no compensator gives one.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Final

from hil.reference.base import Reference
from kernel.errors import ModelError

#: The smallest default half-width of the zero-velocity region [m/s] (000 gives no value; the
#: sinc compensator's default too).
DEFAULT_EPSILON: Final = 1e-4


class VelocityPattern(Enum):
    """A zero-velocity pattern (000 Fig. 7): ``origin`` and ``heading`` are +-1."""

    P2N = (1, -1)
    N2P = (-1, 1)
    P2P = (1, 1)
    N2N = (-1, -1)

    @property
    def origin(self) -> int:
        return self.value[0]

    @property
    def heading(self) -> int:
        return self.value[1]

    @property
    def reversal(self) -> bool:
        return self.origin != self.heading


_BY_SIGNS = {p.value: p for p in VelocityPattern}


class PatternClassifier:
    """Labels each reference sample (velocity [m/s], acceleration [m/s^2]); ``epsilon`` [m/s]
    > 0 is the half-width of the zero-velocity region."""

    __slots__ = ("_moving", "_p", "epsilon")

    def __init__(self, epsilon: float) -> None:
        if not (epsilon > 0.0 and math.isfinite(epsilon)):
            raise ModelError(
                f"PatternClassifier: epsilon must be finite and > 0 m/s, got {epsilon!r}"
            )
        self.epsilon = float(epsilon)
        self._p = 0  # acceleration sign label p_k (0 until the first non-zero acceleration)
        self._moving = 0  # sign of the velocity before the zero region (0: from rest)

    def update(self, velocity: float, acceleration: float) -> VelocityPattern | None:
        """The pattern of this sample (None outside the zero-velocity region)."""
        if acceleration > 0.0:
            self._p = 1
        elif acceleration < 0.0:
            self._p = -1
        if abs(velocity) > self.epsilon:
            self._moving = 1 if velocity > 0.0 else -1
            return None
        if self._moving == 0 or self._p == 0:
            return None
        return _BY_SIGNS[(self._moving, self._p)]

    def reset(self) -> None:
        self._p = 0
        self._moving = 0


def default_epsilon(reference: Reference, h: float) -> float:
    """The zero-velocity half-width [m/s] for ``reference`` stepped every ``h`` [s]:
    max(:data:`DEFAULT_EPSILON`, 2 h max|a_ref|).

    Twice the largest velocity change of one cycle, so that a velocity passing through zero
    leaves at least two samples in the region (a threshold below one cycle's change could be
    stepped over, losing the pattern); and no less than 1e-4 m/s, which the shipped references
    (0.1 m/s^2 at 2500 Hz, 0.028 m/s^2 at 2000 Hz: 4e-5 and 1.4e-5 m/s a cycle) all get.
    """
    if not (h > 0.0 and math.isfinite(h)):
        raise ModelError(f"default_epsilon: the cycle h must be finite and > 0 s, got {h!r}")
    return max(DEFAULT_EPSILON, 2.0 * h * reference.largest_acceleration(h))
