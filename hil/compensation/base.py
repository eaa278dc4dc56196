"""What a friction compensator is to the control law, and the two generic ones.

A compensator gives one force [N] per control cycle (002 eq. 6.1: u = m a_r + F + C(e)). It
sees the reference sample, the ``effort`` (this cycle's command without the friction term:
inertia feedforward plus feedback, the sign 002 eq. 6.3 switches on at rest) and the
``command`` (the previous cycle's total, what the drive was last asked for: 000's T_b).

Most compensators are a :class:`~friction.FrictionModel` of the shared library stepped
with the reference velocity (:class:`ModelFeedforward`): the emulated drive's ground truth and
the compensator are then the same code with different parameters.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence

from friction.base import FrictionModel
from hil.reference.base import ReferenceSample


class Compensator(ABC):
    """A friction compensator stepped once per control cycle."""

    @abstractmethod
    def step(self, ref: ReferenceSample, effort: float, command: float) -> float:
        """The compensation force [N] for this cycle.

        :param ref: this cycle's reference (position [m], velocity [m/s], acceleration [m/s^2]).
        :param effort: this cycle's command without the friction term [N].
        :param command: the previous cycle's total command [N] (0 in the first cycle).
        """

    @abstractmethod
    def reset(self) -> None:
        """Return to the initial state."""


class ModelFeedforward(Compensator):
    """A friction model stepped with the reference velocity and the cycle ``h`` [s]."""

    __slots__ = ("h", "model")

    def __init__(self, model: FrictionModel, h: float) -> None:
        self.model = model
        self.h = float(h)

    def step(self, ref: ReferenceSample, effort: float, command: float) -> float:
        return self.model.step(ref.velocity, self.h)

    def reset(self) -> None:
        self.model.reset()


class CompensatorSum(Compensator):
    """The sum of several compensators (001's static + GMS feedforward)."""

    def __init__(self, parts: Sequence[Compensator]) -> None:
        self.parts = tuple(parts)

    def step(self, ref: ReferenceSample, effort: float, command: float) -> float:
        return math.fsum(p.step(ref, effort, command) for p in self.parts)

    def reset(self) -> None:
        for p in self.parts:
            p.reset()
