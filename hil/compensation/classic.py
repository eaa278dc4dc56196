"""002's classic compensator (eq. 6.3): the asymmetric static model, switching at rest.

    F = g+(v) + Fv+ v    v > 0
        Fs+              v = 0 and sign(u) > 0
        Fs-              v = 0 and sign(u) < 0
        g-(v) + Fv- v    v < 0

v is the reference velocity; u the control effort (here: this cycle's command without the
friction term, the force the controller asks for beyond friction); Fs- is applied with the
sign of the motion it opposes, i.e. as -Fs- (the library's sign convention). With u = 0 at
rest the force is 0. There is no presliding: the force jumps by Fs+ + Fs- at a reversal,
which is the overcompensation 002 chapter 7 shows.
"""

from __future__ import annotations

from friction.stribeck import StribeckCurve
from hil.compensation.base import Compensator
from hil.reference.base import ReferenceSample


class ClassicCompensator(Compensator):
    """002 eq. 6.3 on the asymmetric Stribeck ``curve``."""

    def __init__(self, curve: StribeckCurve) -> None:
        self.curve = curve

    def step(self, ref: ReferenceSample, effort: float, command: float) -> float:
        v = ref.velocity
        if v != 0.0:
            return self.curve.steady_state(v)
        if effort > 0.0:
            return self.curve.positive.static
        if effort < 0.0:
            return -self.curve.negative.static
        return 0.0

    def reset(self) -> None:
        return None
