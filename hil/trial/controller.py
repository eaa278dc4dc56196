"""A trial's controller side of one cycle: reference, control law, and the cycle's record.

:class:`TrialController` is what every engine runs per cycle (the bus engines through
:class:`~hil.link.cyclic.CyclicMaster`, the direct engine in its own loop): cycle ``k``'s
reference at ``k h``, its zero-velocity pattern, the law's force from the feedback, and the
recorded :class:`~hil.recording.schemas.ControllerCycle` of what was sent. Every cycle the
axis' :class:`~hil.control.supervisor.AxisSupervisor` judges the feedback and the law's force
(a trip raises :class:`~hil.link.cyclic.TripError`, which the engine answers with a quick stop)
and shapes the force sent (soft start, slew limit): ``u_total`` records what the law asked,
``u_sent`` what went to the drive.

The pattern (000's P2N, N2P, P2P, N2N) comes from a
:class:`~hil.reference.patterns.PatternClassifier` of the controller's own, stepped on the
reference every cycle whatever the compensator, with the sinc compensator's epsilon when the
trial's compensator is sinc (so the recording labels the cycles as the compensator did), else
:func:`~hil.reference.patterns.default_epsilon` of the reference and the cycle.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

from hil.control.law import ControlTerms
from hil.control.supervisor import AxisSupervisor, DeadlineMonitor, Limits
from hil.link.base import Feedback
from hil.link.cyclic import CycleRecord, TripError
from hil.recording import ControllerCycle
from hil.reference.base import ReferenceSample
from hil.reference.patterns import PatternClassifier, VelocityPattern, default_epsilon
from hil.trial.prepare import PreparedTrial

__all__ = ["AxesController", "TrialController", "pattern_epsilon"]

#: A pattern's recorded label.
_LABELS: Final[dict[VelocityPattern | None, str]] = {p: p.name for p in VelocityPattern}
_LABELS[None] = ""


def pattern_epsilon(trial: PreparedTrial) -> float:
    """The half-width [m/s] of the zero-velocity region the trial's cycles are labelled with:
    :func:`~hil.reference.patterns.default_epsilon` of its reference, whatever the compensator
    (so that runs with and without one are measured over the same regions)."""
    return default_epsilon(trial.reference, 1.0 / trial.plan.rate)


class TrialController:
    """The reference, control law and supervision of ``trial`` (one axis), one cycle at a
    time; ``slot`` is the place of its drive in the cycle's feedback and forces;
    ``peak_force`` [N] the drive's largest force (the soft start ramps up to it; default the
    law's limit)."""

    def __init__(
        self, trial: PreparedTrial, slot: int = 0, peak_force: float | None = None
    ) -> None:
        self.trial = trial
        self.slot = slot
        self.node_id = trial.spec.node_id
        self.h = 1.0 / trial.plan.rate
        self.terms: ControlTerms | None = None  # of the last cycle
        self.ref: ReferenceSample = trial.reference.sample(0.0)
        self.patterns = PatternClassifier(pattern_epsilon(trial))
        self.pattern = ""  # of the last cycle: a VelocityPattern name, "" for none
        force = trial.law.force_limit if peak_force is None else peak_force
        self.supervisor = AxisSupervisor(limits_of(trial), self.h, force, self.node_id)

    def control(self, k: int, feedback: Sequence[Feedback]) -> list[float]:
        """Cycle ``k``'s force command [N at the nut] from its feedback (and the reference's
        pattern: call once a cycle, in order), as the supervision shapes it.

        :raises TripError: when the feedback or the law's force is beyond a limit.
        """
        fb = feedback[self.slot]
        self.ref = ref = self.trial.reference.sample(k * self.h)
        self.pattern = _LABELS[self.patterns.update(ref.velocity, ref.acceleration)]
        self.terms = out = self.trial.law.step(ref, fb.position, fb.velocity)
        supervisor = self.supervisor
        reason = supervisor.check(k, ref.position, fb.position, fb.velocity, fb.fresh, out.total)
        if reason:
            raise TripError(reason)
        force = supervisor.shape(k, out.total, out.feedback + sum(out.extra))
        if force != out.total:
            self.trial.law.command_sent(force)
        return [force]

    def record(self, record: CycleRecord) -> ControllerCycle:
        """The recorded cycle (the last one :meth:`control` computed): reference and its
        pattern, feedback, the law's terms, what was sent."""
        out, ref, fb = self.terms, self.ref, record.feedback[self.slot]
        assert out is not None
        return ControllerCycle(
            cycle=record.index,
            t=record.index * self.h,
            ref_position=ref.position,
            ref_velocity=ref.velocity,
            ref_acceleration=ref.acceleration,
            pattern=self.pattern,
            position=fb.position,
            velocity=fb.velocity,
            error=out.error,
            velocity_error=out.velocity_error,
            u_inertia=out.inertia,
            u_friction=out.friction,
            u_feedback=out.feedback,
            u_extra=sum(out.extra),
            u_total=out.total,
            u_sent=record.forces[self.slot],
            fresh=fb.fresh,
            slack=record.slack,
            node_id=self.node_id,
        )


def limits_of(trial: PreparedTrial) -> Limits:
    """The limits of a prepared trial's axis (its spec holds every key once prepared)."""
    return Limits(**trial.spec.limits)


class AxesController:
    """The controllers of every axis of ``trial`` (one for a one-axis trial), in the order
    of the cycle's drives: one cycle computes every axis' force, and records one
    :class:`~hil.recording.schemas.ControllerCycle` per axis; ``peak_forces`` [N] each
    drive's largest force (default: each law's limit). In real time it watches the deadlines
    (:meth:`cycle_ended`, the first axis' limits)."""

    def __init__(self, trial: PreparedTrial, peak_forces: Sequence[float] | None = None) -> None:
        trials = trial.axis_trials()
        forces = [None] * len(trials) if peak_forces is None else list(peak_forces)
        self.axes = [
            TrialController(t, i, f) for i, (t, f) in enumerate(zip(trials, forces, strict=True))
        ]
        self.deadlines = DeadlineMonitor(limits_of(trials[0]), trial.plan.rate)

    def cycle_ended(self, k: int, missed: int) -> str:
        """Cycle ``k`` passed ``missed`` deadlines (real time): a trip's reason, or empty."""
        return self.deadlines.cycle_ended(k, missed)

    def control(self, k: int, feedback: Sequence[Feedback]) -> list[float]:
        """Cycle ``k``'s force command of each axis [N at the nut], in drive order.

        :raises TripError: the first axis' trip, once every axis has computed this cycle (so
            that the tripping cycle can be recorded whole, :meth:`records`).
        """
        forces: list[float] = []
        trip: TripError | None = None
        for c in self.axes:
            try:
                forces.append(c.control(k, feedback)[0])
            except TripError as err:
                trip = trip or err
                forces.append(0.0)
        if trip is not None:
            raise trip
        return forces

    def records(self, record: CycleRecord) -> list[ControllerCycle]:
        """The recorded cycle of each axis (the last one :meth:`control` computed)."""
        return [c.record(record) for c in self.axes]
