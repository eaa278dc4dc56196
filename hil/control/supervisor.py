"""The controller side's supervision: the limits a trial trips on, and the shaping of the force.

Every engine calls it once per cycle (the bus engines from their cycle loop, the direct engine
from its own), before the force goes to the drive:

* :class:`AxisSupervisor`, one per axis: trips on the following error |x_r - x_m|, the measured
  speed, stale feedback (cycles in a row, and the fraction over a window) and a non-finite
  force; and shapes the force that is sent: the soft start bounds the feedback's share
  (feedback and extra terms: what an error at enable makes) by a bound that ramps from 0 to
  the peak force, the reference's planned feedforward (inertia, friction) passing from the
  first cycle; then the slew limit bounds the change from the last force sent.
* :class:`DeadlineMonitor`, one per cycle loop (real time): trips on deadlines missed in a row
  and on the fraction of the window's periods missed.

A trip is a one-line reason naming the limit (its ``[limits]`` key), the value and the cycle;
what to do with it (quick stop, disable, record) is the engine's. Pure: numbers in, numbers
out, SI inside (the reasons display µm and mm/s).

Defaults (:func:`default_limits`) come from the plant (peak force F at the nut, moving mass m,
cycle h), the reference (its span of positions and its peak speed) and the trial's position
limits; none is off:

================= =====================================================================
following_error   10 % of the reference's span, at least 1 mm (with an excitation that moves
                  the axis a distance d with the feedback off by design, a break-away ramp's
                  slide: 3 d instead, the slide and the coast after it), and at most half the
                  margin from the reference to the position limits (a trip leaves the other
                  half for the stop)
velocity          1.25 x the reference's peak speed + the speed the peak force gives the
                  mass in 10 cycles (10 h F / m: a hold or a slow reference still moves),
                  at most 90 % of the fastest speed the velocity feedback can report (a
                  tacho's ADC range: a limit beyond it could never trip)
stale_cycles      5 cycles in a row (older feedback costs the loop most of its phase
                  margin: 5 cycles at 2500 Hz are 32 degrees at a 45 Hz crossover)
stale_fraction    20 % of the window's cycles
missed_deadlines  5 deadlines in a row (the drive's own SYNC watchdog waits 20 periods:
                  the controller trips first)
missed_fraction   20 % of the window's periods
window            0.1 s (at least 10 cycles)
force_slew        the peak force per cycle, F / h (a full reversal takes two cycles)
soft_start        10 ms (20 to 25 cycles: an error at enable ramps in instead of jumping)
================= =====================================================================
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields

from kernel.errors import ConfigError
from kernel.params import check_number

__all__ = [
    "LIMIT_KEYS",
    "LIMIT_UNITS",
    "AxisSupervisor",
    "DeadlineMonitor",
    "Limits",
    "default_limits",
    "limit_tag",
    "tripped_on",
]

TRIP = "supervision"
"""How every trip's reason begins (the controller side tripped, not the drive)."""


def limit_tag(key: str, value: str = "") -> str:
    """How a trip's reason names the limit it tripped on: ``(limits.KEY)``, or with the
    limit's value as shown, ``(limits.KEY VALUE)``."""
    return f"{_TAG_START}{key} {value})" if value else f"{_TAG_START}{key})"


def tripped_on(reason: str, key: str) -> bool:
    """True if ``reason`` (a run's, or a text quoting it) holds a trip of the supervision on
    the limit ``key`` (a ``[limits]`` key), as :func:`limit_tag` names it."""
    tag = f"{_TAG_START}{key}"
    return f"{TRIP}: " in reason and (f"{tag})" in reason or f"{tag} " in reason)


_TAG_START = "(limits."


@dataclass(frozen=True)
class Limits:
    """The limits of one axis (the ``[limits]`` table): following_error [m], velocity [m/s],
    stale_cycles (in a row), stale_fraction (of the window's cycles), missed_deadlines (in a
    row, real time), missed_fraction (of the window's periods), window [s], force_slew [N/s],
    soft_start [s]. Each is the largest value allowed: beyond it, the trial trips."""

    following_error: float
    velocity: float
    stale_cycles: int
    stale_fraction: float
    missed_deadlines: int
    missed_fraction: float
    window: float
    force_slew: float
    soft_start: float

    def __post_init__(self) -> None:
        owner = "limits"
        for key in ("following_error", "velocity", "window", "force_slew", "soft_start"):
            check_number(owner, key, getattr(self, key), LIMIT_UNITS[key], above=0.0)
        for key in ("stale_fraction", "missed_fraction"):
            check_number(owner, key, getattr(self, key), "", above=0.0, at_most=1.0)
        for key in ("stale_cycles", "missed_deadlines"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(owner, key, f"a whole number of cycles >= 1, got {value!r}")


LIMIT_UNITS = {
    "following_error": "m", "velocity": "m/s", "stale_cycles": "cycles", "stale_fraction": "",
    "missed_deadlines": "deadlines", "missed_fraction": "", "window": "s",
    "force_slew": "N/s", "soft_start": "s",
}  # fmt: skip
LIMIT_KEYS: tuple[str, ...] = tuple(f.name for f in fields(Limits))
"""The keys of a ``[limits]`` table, in order."""

FOLLOWING_ERROR_SHARE = 0.1
"""The default following-error limit's share of the reference's span."""
FOLLOWING_ERROR_FLOOR = 1e-3
"""[m] the default following-error limit's least value."""
FREE_TRAVEL_FACTOR = 3.0
"""The default following-error limit over an excitation's designed travel with the feedback
off (a break-away ramp slides 1 mm and coasts 0.07-0.32 mm after it on the emulated
HapticMaster)."""
VELOCITY_FACTOR = 1.25
"""The default speed limit over the reference's peak speed."""
VELOCITY_CYCLES = 10
"""Cycles of the peak force whose speed the default speed limit adds."""
MEASURABLE_SHARE = 0.9
"""The default speed limit's largest share of the fastest speed the feedback can report."""


def default_limits(
    *,
    h: float,
    peak_force: float,
    mass: float,
    span: tuple[float, float],
    peak_velocity: float,
    position_limits: tuple[float, float] | None = None,
    measurable_velocity: float = math.inf,
    free_travel: float = 0.0,
) -> Limits:
    """The default limits (see the module's table) of an axis with ``peak_force`` [N] at the
    nut and a moving ``mass`` [kg], cycled every ``h`` [s], on a reference whose positions
    span ``span`` [m] (low, high) at up to ``peak_velocity`` [m/s]; ``position_limits`` [m]
    the drive's software limits, if any; ``measurable_velocity`` [m/s] the fastest speed its
    velocity feedback reports (a saturating tacho's; inf: no bound); ``free_travel`` [m] how
    far an excitation moves the axis with the feedback off by design (0: none)."""
    low, high = span
    if free_travel > 0.0:
        following = FREE_TRAVEL_FACTOR * free_travel
    else:
        following = max(FOLLOWING_ERROR_FLOOR, FOLLOWING_ERROR_SHARE * (high - low))
    if position_limits is not None:
        margin = min(low - position_limits[0], position_limits[1] - high)
        if margin > 0.0:
            following = min(following, 0.5 * margin)
    window = max(0.1, 10 * h)
    return Limits(
        following_error=following,
        velocity=min(
            VELOCITY_FACTOR * peak_velocity + VELOCITY_CYCLES * h * peak_force / mass,
            MEASURABLE_SHARE * measurable_velocity,
        ),
        stale_cycles=5,
        stale_fraction=0.2,
        missed_deadlines=5,
        missed_fraction=0.2,
        window=window,
        force_slew=peak_force / h,
        soft_start=0.01,
    )


def _cycles(seconds: float, h: float) -> int:
    return max(1, round(seconds / h))


class AxisSupervisor:
    """The limits of one axis (node ``node_id``), cycled every ``h`` [s] with a drive whose
    largest force is ``peak_force`` [N] (the soft start's bound ramps up to it). Call
    :meth:`check` then :meth:`shape` once a cycle, in order."""

    def __init__(self, limits: Limits, h: float, peak_force: float, node_id: int) -> None:
        self.limits = limits
        self.h = check_number("AxisSupervisor", "h", h, "s", above=0.0)
        self.peak_force = check_number(
            "AxisSupervisor", "peak_force", peak_force, "N", above=0.0, allow_inf=True
        )
        self.node_id = node_id
        self._stale_run = 0
        self._window: deque[bool] = deque(maxlen=_cycles(limits.window, h))
        self._stale_in_window = 0
        self._soft_cycles = limits.soft_start / h
        self._step = limits.force_slew * h  # [N] the most the force may change in a cycle
        self._sent = 0.0  # the last force shaped [N]: zero before the first

    def _trip(self, k: int, what: str) -> str:
        return f"{TRIP}: node {self.node_id}: {what} at cycle {k}"

    def check(
        self,
        k: int,
        ref_position: float,
        position: float,
        velocity: float,
        fresh: bool,
        force: float,
    ) -> str:
        """Cycle ``k``'s verdict on the feedback (position [m], velocity [m/s], ``fresh``)
        against the reference position [m] and on the law's ``force`` [N]: the reason of the
        trip, empty to carry on."""
        limits = self.limits
        window = self._window
        if len(window) == window.maxlen:
            self._stale_in_window -= window[0]
        window.append(not fresh)
        self._stale_in_window += not fresh
        self._stale_run = 0 if fresh else self._stale_run + 1
        if self._stale_run > limits.stale_cycles:
            return self._trip(
                k, f"no fresh feedback for {self._stale_run} cycles in a row "
                + limit_tag("stale_cycles", str(limits.stale_cycles)),
            )  # fmt: skip
        if len(window) == window.maxlen:
            share = self._stale_in_window / len(window)
            if share > limits.stale_fraction:
                return self._trip(
                    k, f"{share:.0%} of the last {len(window)} cycles without fresh feedback "
                    + limit_tag("stale_fraction", f"{limits.stale_fraction:.0%}"),
                )  # fmt: skip
        error = ref_position - position
        if not abs(error) <= limits.following_error:  # NaN trips too
            return self._trip(
                k, f"following error {error * 1e6:.2f} µm beyond "
                f"{limits.following_error * 1e6:.2f} µm " + limit_tag("following_error"),
            )  # fmt: skip
        if not abs(velocity) <= limits.velocity:
            return self._trip(
                k, f"velocity {velocity * 1e3:.2f} mm/s beyond {limits.velocity * 1e3:.2f} "
                "mm/s " + limit_tag("velocity"),
            )  # fmt: skip
        if not math.isfinite(force):
            return self._trip(k, f"the control law gave a non-finite force ({force!r} N)")
        return ""

    def shape(self, k: int, force: float, feedback: float) -> float:
        """The force [N] to send in cycle ``k`` for the law's ``force`` [N], of which
        ``feedback`` [N] is the feedback's share (feedback and extra terms; the rest is
        planned from the reference: inertia, friction): the soft start bounds the share, the
        slew limit the change from the last force sent. Within both, ``force`` unchanged."""
        bound = self.peak_force * min(1.0, (k + 1) / self._soft_cycles)
        if feedback > bound:
            force += bound - feedback
        elif feedback < -bound:
            force -= bound + feedback
        last, step = self._sent, self._step
        force = min(max(force, last - step), last + step)
        self._sent = force
        return force


class DeadlineMonitor:
    """The deadlines of one real-time cycle loop at ``rate`` [Hz]; call :meth:`cycle_ended`
    after every cycle with how many deadlines it passed (0: on time)."""

    def __init__(self, limits: Limits, rate: float) -> None:
        self.limits = limits
        self.periods = _cycles(limits.window, 1.0 / rate)  # the window [periods]
        self._run = 0
        self._window: deque[int] = deque()  # missed deadlines of each cycle (0: on time)
        self._spanned = 0  # periods the window's cycles span
        self._missed = 0  # deadlines they missed

    def cycle_ended(self, k: int, missed: int) -> str:
        """Cycle ``k`` passed ``missed`` deadlines (it spanned that many periods, the cycles
        skipped after it included; 0: on time, one period): the trip's reason, or empty."""
        limits = self.limits
        self._run = self._run + missed if missed else 0
        if self._run > limits.missed_deadlines:
            return (
                f"{TRIP}: {self._run} deadlines missed in a row "
                f"{limit_tag('missed_deadlines', str(limits.missed_deadlines))} at cycle {k}"
            )
        window = self._window
        window.append(missed)
        self._spanned += max(1, missed)
        self._missed += missed
        while len(window) > 1 and self._spanned - max(1, window[0]) >= self.periods:
            first = window.popleft()
            self._spanned -= max(1, first)
            self._missed -= first
        if self._spanned >= self.periods:
            share = self._missed / self._spanned
            if share > limits.missed_fraction:
                return (
                    f"{TRIP}: {share:.0%} of the last {self._spanned} periods missed their "
                    f"deadline {limit_tag('missed_fraction', f'{limits.missed_fraction:.0%}')} "
                    f"at cycle {k}"
                )
        return ""
