"""000's inverse-model disturbance observer (section 2.2, Fig. 5), as an extra control term.

Nominal plant (rigid body at the nut, SI): m dv/dt + b v = u - d, with d the disturbance
(friction, load). The observer estimates d through a first-order low-pass Q(s) = w / (s + w):

    d_hat = Q(s) [u - (m s + b) v]

and the law adds d_hat to its command. With friction feedforward F_c in the law, u is the
command less F_c (:class:`~hil.control.law.ControlLaw` passes that), so the observer estimates
the friction the compensator leaves and the two do not count it twice. Discrete, per control
cycle k with that previous command u_(k-1) (what acted over the last cycle) and the measured
velocity v_k:

    raw_k   = u_(k-1) - m (v_k - v_(k-1)) / h - b v_k
    d_hat_k = a d_hat_(k-1) + (1 - a) raw_k,    a = exp(-2 pi f h)

(the pole of Q mapped exactly; the derivative a backward difference over the same cycle that
u_(k-1) acted on). 000 uses 80 Hz on its stage; the bandwidth must stay below what the
nominal model describes (below the first resonance of a compliant axis). The estimate is
limited to +-``limit`` [N] so a bad velocity signal cannot run away with the command.
"""

from __future__ import annotations

import math

from hil.control.lti import check_sample_time
from hil.reference.base import ReferenceSample
from kernel.params import check_number

_OWNER = "DisturbanceObserver"


class DisturbanceObserver:
    """d_hat = Q(s) [u - (m s + b) v] with Q a first-order low-pass of ``bandwidth`` [Hz].

    :param bandwidth: f [Hz] > 0, below the Nyquist frequency 1 / (2 h).
    :param h: control cycle [s].
    :param mass: nominal mass m [kg] > 0 (the moving mass at the nut).
    :param viscous: nominal viscous coefficient b [N s/m] >= 0.
    :param limit: bound on |d_hat| [N] > 0.
    """

    __slots__ = (
        "_a",
        "_estimate",
        "_previous_velocity",
        "bandwidth",
        "h",
        "limit",
        "mass",
        "viscous",
    )

    def __init__(
        self,
        bandwidth: float,
        h: float,
        mass: float,
        viscous: float = 0.0,
        limit: float = math.inf,
    ) -> None:
        self.h = check_sample_time(_OWNER, h)
        self.bandwidth = check_number(
            _OWNER, "bandwidth", bandwidth, "Hz (below the Nyquist frequency)", above=0.0,
            below=0.5 / self.h,
        )  # fmt: skip
        self.mass = check_number(_OWNER, "mass", mass, "kg", above=0.0)
        self.viscous = check_number(_OWNER, "viscous", viscous, "N s/m", at_least=0.0)
        self.limit = check_number(_OWNER, "limit", limit, "N", above=0.0, allow_inf=True)
        self._a = math.exp(-2.0 * math.pi * self.bandwidth * self.h)
        self._estimate = 0.0
        self._previous_velocity: float | None = None

    @property
    def estimate(self) -> float:
        """The current disturbance estimate d_hat [N]."""
        return self._estimate

    def step(
        self, ref: ReferenceSample, position: float, velocity: float, previous_command: float
    ) -> float:
        """The force [N] to add this cycle: the updated estimate d_hat."""
        last = self._previous_velocity
        self._previous_velocity = velocity
        if last is None:
            return self._estimate  # the first cycle: no derivative yet
        raw = previous_command - self.mass * (velocity - last) / self.h - self.viscous * velocity
        estimate = self._a * self._estimate + (1.0 - self._a) * raw
        self._estimate = min(self.limit, max(-self.limit, estimate))
        return self._estimate

    def reset(self) -> None:
        self._estimate = 0.0
        self._previous_velocity = None
