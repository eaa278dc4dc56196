"""The trial's control law (002 eq. 6.1-6.2):

    u = m a_r + F_c(v_r) + C(x_r - x_m) [+ extra terms]    [N]

- inertia feedforward m a_r: ``mass`` m [kg] times the reference acceleration [m/s^2]
  (002's k_a = 0.0035 is in its software units; m = 22 kg is the SI value, 002 eq. 4.5); or
  000's perfect tracking feedforward (``ptc``), the feedback then acting on the nominal
  model's trajectory x_n - x_m instead of x_r - x_m;
- friction feedforward F_c: a :class:`~hil.compensation.Compensator`, stepped every cycle with
  the reference, the effort (inertia + feedback of this cycle, the sign 002 eq. 6.3 switches
  on at rest) and the previous total command; a plain :class:`~friction.FrictionModel` is
  stepped with the REFERENCE velocity and h (feedforward, as in 002 figure 6.1);
- feedback C(e): a :class:`~hil.control.base.FeedbackController` on e = x_r - x_m [m] (and,
  if ``use_velocity_error``, on v_r - v_m [m/s]);
- extra terms: a disturbance observer (000's inverse-model DOB,
  :class:`~hil.control.dob.DisturbanceObserver`) or any other additive force. Each is an
  :class:`ExtraTerm`; it sees the reference, the measurements and the previous cycle's
  command less its friction feedforward, which is what a DOB needs: d_hat = Q(s) (u - F_c -
  P_n^-1(s) y) estimates the friction the compensator leaves, so the two add up to the
  friction instead of counting it twice (with the total u, the DOB would estimate all of it
  and the law would add F_c on top: 100 % overcompensation below the DOB's bandwidth).

The law is pure: no clock, no I/O; one :meth:`ControlLaw.step` per control cycle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from friction.base import FrictionModel
from hil.compensation.base import Compensator, ModelFeedforward
from hil.control.base import FeedbackController
from hil.control.lti import check_sample_time
from hil.control.ptc import PerfectTracking
from hil.reference.base import ReferenceSample
from kernel.errors import ConfigError
from kernel.params import check_number

_OWNER = "ControlLaw"


class ExtraTerm(Protocol):
    """An additional force term of the control law, e.g. a disturbance observer.

    ``step`` is called once per cycle after the feedforward and feedback terms, with the
    reference sample, the measured position [m] and velocity [m/s], and the previous cycle's
    command [N] without its friction feedforward (0 in the first); it returns the force [N]
    to add.
    """

    def step(
        self, ref: ReferenceSample, position: float, velocity: float, previous_command: float
    ) -> float:
        """The term's force [N] for this cycle."""
        ...

    def reset(self) -> None:
        """Return to the initial state."""
        ...


@dataclass(frozen=True, slots=True)
class ControlTerms:
    """One cycle of the control law.

    t [s]; error = x_r - x_m [m]; velocity_error = v_r - v_m [m/s]; inertia = m a_r [N];
    friction = F_c(v_r) [N] (0 without a compensator); feedback = C(e) [N]; extra: the
    :class:`ExtraTerm` forces [N] in order; total = the sum of all [N].
    """

    t: float
    error: float
    velocity_error: float
    inertia: float
    friction: float
    feedback: float
    extra: tuple[float, ...]
    total: float


class ControlLaw:
    """u = m a_r + F_c(v_r) + C(x_r - x_m) + sum(extra) [N], stepped every ``h`` [s].

    :param feedback: the feedback controller; its sample time must be ``h``.
    :param h: control cycle [s] (> 0): 1/2500 s for the HapticMaster, 1/2000 s for the stage.
    :param mass: inertia feedforward m [kg] (>= 0; 0 switches it off).
    :param compensator: friction compensator (a friction model is stepped with (v_r, h));
        None for none.
    :param extra_terms: additional :class:`ExtraTerm` objects (the DOB hook), in order.
    :param use_velocity_error: pass v_r - v_m to the feedback controller instead of letting it
        differentiate the position error (only for controllers with ``uses_velocity_error``).
    :param ptc: 000's perfect tracking feedforward (:mod:`hil.control.ptc`) instead of m a_r:
        it is the ``inertia`` term, and the feedback acts on the nominal model's trajectory
        less the measurement; the errors returned stay the tracking errors x_r - x_m.
    :param force_limit: the largest force the drive applies [N]: the extra terms (the DOB) are
        given the previous command within it, what acted, so that they do not wind up while
        the amplifier saturates.
    """

    __slots__ = (
        "_previous",
        "_previous_friction",
        "compensator",
        "extra_terms",
        "feedback",
        "force_limit",
        "h",
        "mass",
        "ptc",
        "use_velocity_error",
    )

    def __init__(
        self,
        feedback: FeedbackController,
        h: float,
        mass: float = 0.0,
        compensator: Compensator | FrictionModel | None = None,
        extra_terms: Sequence[ExtraTerm] = (),
        use_velocity_error: bool = False,
        ptc: PerfectTracking | None = None,
        force_limit: float = math.inf,
    ) -> None:
        self.h = check_sample_time(_OWNER, h)
        if not math.isclose(feedback.h, self.h, rel_tol=1e-12):
            raise ConfigError(
                _OWNER, "h", f"the feedback controller's sample time {feedback.h!r} s, got {h!r}"
            )
        if use_velocity_error and not feedback.uses_velocity_error:
            raise ConfigError(
                _OWNER,
                "use_velocity_error",
                f"False for {type(feedback).__name__} (it differentiates the position error)",
            )
        self.feedback = feedback
        self.mass = check_number(_OWNER, "mass", mass, "kg", at_least=0.0)
        if isinstance(compensator, FrictionModel):
            compensator = ModelFeedforward(compensator, self.h)
        self.compensator: Compensator | None = compensator
        self.extra_terms: tuple[ExtraTerm, ...] = tuple(extra_terms)
        self.use_velocity_error = bool(use_velocity_error)
        if ptc is not None and not math.isclose(ptc.h, self.h, rel_tol=1e-12):
            raise ConfigError(_OWNER, "ptc", f"PTC at the control period {self.h!r} s")
        self.ptc = ptc
        self.force_limit = check_number(
            _OWNER, "force_limit", force_limit, "N", above=0.0, allow_inf=True
        )
        self._previous = 0.0
        self._previous_friction = 0.0

    def step(self, ref: ReferenceSample, position: float, velocity: float) -> ControlTerms:
        """One control cycle with the reference ``ref`` and the measured ``position`` [m] and
        ``velocity`` [m/s]; returns every term [N] and the (tracking) errors."""
        error = ref.position - position
        velocity_error = ref.velocity - velocity
        ptc = self.ptc
        if ptc is None:
            inertia = self.mass * ref.acceleration
            loop_error, loop_velocity_error = error, velocity_error
        else:  # the feedback follows the nominal model the feedforward drives (000 Fig. 5)
            inertia, model_position, model_velocity = ptc.step()
            loop_error, loop_velocity_error = model_position - position, model_velocity - velocity
        if self.use_velocity_error:
            feedback = self.feedback.step(loop_error, loop_velocity_error)
        else:
            feedback = self.feedback.step(loop_error)
        previous = self._previous
        compensator = self.compensator
        friction = (
            0.0 if compensator is None else compensator.step(ref, inertia + feedback, previous)
        )
        limit = self.force_limit
        acted = min(max(previous, -limit), limit)  # what the drive applied (within its limit)
        unmodelled = acted - self._previous_friction  # what the extra terms must explain
        extra = tuple(term.step(ref, position, velocity, unmodelled) for term in self.extra_terms)
        total = inertia + friction + feedback + math.fsum(extra)
        self._previous = total
        self._previous_friction = friction
        return ControlTerms(ref.t, error, velocity_error, inertia, friction, feedback, extra, total)

    def command_sent(self, force: float) -> None:
        """The force [N] that went to the drive this cycle, when it is not the total the law
        asked (the supervision shaped it): the next cycle's compensator and extra terms see
        it as the previous command."""
        self._previous = force

    def reset(self) -> None:
        """Reset the feedback controller, the compensator and every extra term."""
        self.feedback.reset()
        if self.ptc is not None:
            self.ptc.reset()
        if self.compensator is not None:
            self.compensator.reset()
        for term in self.extra_terms:
            term.reset()
        self._previous = 0.0
        self._previous_friction = 0.0
