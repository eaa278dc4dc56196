"""Runs at constant velocity and holds at rest: the references of identification (002 5.1, 4.2).

A :class:`RunsReference` is a sequence of steps from rest at ``offset``: a *run* (a raised-
cosine bump from rest to the velocity v at the peak acceleration a, a hold at v, a bump back to
rest: 2 v^2 / a + v hold of travel, see :mod:`hil.reference.smooth`) or a *rest* (a hold at
v = 0 for a time). Every hold at v != 0 has a settled, measured part: its first
``settle`` seconds are left for the loop and the presliding transition to die out (settle =
max(settle_time, settle_distance / |v|)), the rest is a :class:`ConstantPart`, which is what a
friction map averages (:meth:`RunsReference.constant_parts`).

:func:`velocity_sweep` lays out 002's friction-map experiment in a stroke: from the start to
the low end of the stroke, then for every velocity a run up and a run back down (both
directions, each as long as the settle and the measured part need, at most the stroke), then,
optionally, a run over the whole stroke and back at one velocity (002 figure 5.2: the friction
over the position). :func:`position_holds` gives rests at several positions joined by runs
(the break-away ramps of 002 5.2 are applied in the rests).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from hil.reference.smooth import Segment, SmoothProfile
from kernel.errors import ConfigError
from kernel.params import check_number

_OWNER = "RunsReference"

DEFAULT_ACCELERATION = 2.0
"""m/s^2: the peak acceleration of the bumps (44 N on the 22 kg HapticMaster)."""
DEFAULT_SETTLE_TIME = 0.25
"""s: the shortest settle after a run reaches its velocity (the loop's transient)."""
DEFAULT_SETTLE_DISTANCE = 1e-3
"""m: the reference's travel settled before measuring: the axis lags a slow reference by the
loop's F / k (130 um at 40 N on the HapticMaster's 3.16e5 N/m), twice that after a reversal,
and then needs twice the presliding displacement of 002 (1.5e-4 m) before every Maxwell-slip
element has reversed: 1 mm leaves a margin."""
DEFAULT_MEASURE_TIME = 0.5
"""s: the shortest measured part of a run."""
DEFAULT_MEASURE_DISTANCE = 3e-4
"""m: the shortest travel of a measured part (slow runs measure over this distance)."""
MARGIN = 5e-3
"""m: the distance kept from the ends of the stroke."""
SWEEP_INSET = 0.01
"""m: the sweep's runs start this far above the low end, inside the map's measured parts (a
map run's first settle is not measured)."""


@dataclass(frozen=True, slots=True)
class Run:
    """A run at ``velocity`` [m/s] (signed, != 0) over ``distance`` [m] (> 0) from rest to
    rest, or, with ``velocity`` 0, a rest of ``distance`` seconds; ``role`` says what it is
    for (``"sweep"``, ``"map"``, ``"move"``, ``"rest"``)."""

    velocity: float
    distance: float
    role: str = "sweep"


@dataclass(frozen=True, slots=True)
class ConstantPart:
    """The settled part of a hold at constant ``velocity`` [m/s]: ``start`` to ``end`` [s],
    from the position ``position`` [m] (the reference's); ``role`` as its run's."""

    start: float
    end: float
    velocity: float
    position: float
    role: str

    @property
    def distance(self) -> float:
        """|velocity| (end - start) [m]."""
        return abs(self.velocity) * (self.end - self.start)


def settle_time(velocity: float, settle_time: float, settle_distance: float) -> float:
    """The settle of a hold at ``velocity`` [m/s]: max(settle_time, settle_distance / |v|) [s]."""
    return max(settle_time, settle_distance / abs(velocity))


class RunsReference(SmoothProfile):
    """Runs and rests from rest at ``offset`` [m] (see the module docstring).

    :param runs: the steps in order.
    :param acceleration: peak acceleration a of every bump [m/s^2] (> 0).
    :param settle_time: shortest settle of a hold [s] (>= 0).
    :param settle_distance: travel settled before the measured part [m] (>= 0).
    :raises ConfigError: a run too short for its two bumps.
    """

    __slots__ = ("_parts", "acceleration", "runs")

    def __init__(
        self,
        runs: Sequence[Run],
        acceleration: float = DEFAULT_ACCELERATION,
        offset: float = 0.0,
        settle_time_s: float = DEFAULT_SETTLE_TIME,
        settle_distance: float = DEFAULT_SETTLE_DISTANCE,
    ) -> None:
        a = check_number(_OWNER, "acceleration", acceleration, "m/s^2", above=0.0)
        x0 = check_number(_OWNER, "offset", offset, "m")
        settle_t = check_number(_OWNER, "settle_time", settle_time_s, "s", at_least=0.0)
        settle_d = check_number(_OWNER, "settle_distance", settle_distance, "m", at_least=0.0)
        if not runs:
            raise ConfigError(_OWNER, "runs", "at least one run")
        segments: list[Segment] = []
        parts: list[ConstantPart] = []
        t, x = 0.0, x0
        for run in runs:
            v = check_number(_OWNER, "velocity", run.velocity, "m/s")
            if v == 0.0:
                rest = check_number(_OWNER, "rest", run.distance, "s", above=0.0)
                segments.append(Segment(t, rest, x, 0.0, 0.0, 0.0))
                t += rest
                continue
            distance = check_number(_OWNER, "distance", run.distance, "m", above=0.0)
            ramp = 2.0 * abs(v) / a  # each bump: T = 2 |v| / a, travel T |v| / 2
            hold = (distance - ramp * abs(v)) / abs(v)
            if hold <= 0.0:
                raise ConfigError(
                    _OWNER, "distance",
                    f"more than the two bumps' {ramp * abs(v):.3g} m of a run at {v:g} m/s "
                    f"with a = {a:g} m/s^2, got {distance:g} m",
                )  # fmt: skip
            acc = math.copysign(a, v)
            up = Segment(t, ramp, x, 0.0, v, acc)
            held = Segment(up.end, hold, up.end_position, v, v, 0.0)
            down = Segment(held.end, ramp, held.end_position, v, 0.0, -acc)
            segments += [up, held, down]
            settle = settle_time(v, settle_t, settle_d)
            if settle < hold:
                start = held.start + settle
                parts.append(ConstantPart(start, held.end, v, held.position + v * settle, run.role))
            t, x = down.end, down.end_position
        self.acceleration = a
        self.runs = tuple(runs)
        self._parts = tuple(parts)
        super().__init__(tuple(segments), x0)

    def constant_parts(self, role: str | None = None) -> tuple[ConstantPart, ...]:
        """The settled constant-velocity parts in time order (of one ``role``, or all)."""
        return tuple(p for p in self._parts if role is None or p.role == role)


def run_distance(
    velocity: float,
    acceleration: float,
    settle_time_s: float = DEFAULT_SETTLE_TIME,
    settle_distance: float = DEFAULT_SETTLE_DISTANCE,
    measure_time: float = DEFAULT_MEASURE_TIME,
    measure_distance: float = DEFAULT_MEASURE_DISTANCE,
) -> float:
    """The travel [m] of a run at ``velocity`` with its settle and its measured part
    (max(measure_time, measure_distance / |v|)) and its two bumps."""
    v = abs(velocity)
    hold = settle_time(v, settle_time_s, settle_distance) + max(measure_time, measure_distance / v)
    return 2.0 * v * v / acceleration + v * hold


def velocity_sweep(
    velocities: Sequence[float],
    stroke: tuple[float, float],
    *,
    start: float = 0.0,
    acceleration: float = DEFAULT_ACCELERATION,
    settle_time_s: float = DEFAULT_SETTLE_TIME,
    settle_distance: float = DEFAULT_SETTLE_DISTANCE,
    measure_time: float = DEFAULT_MEASURE_TIME,
    measure_distance: float = DEFAULT_MEASURE_DISTANCE,
    map_velocity: float = 0.0,
    move_velocity: float = 0.05,
) -> list[Run]:
    """002 5.1's runs in ``stroke`` = (low, high) [m] from ``start`` [m]: a move to the low end
    (at ``move_velocity``; with a map, :data:`SWEEP_INSET` above it), for every velocity (> 0,
    m/s) a run up and one back down, then with ``map_velocity`` > 0 a move to the low end, one
    run up over the whole stroke and one back (the friction over the position). A run longer
    than the stroke keeps the stroke: its measured part is shorter.

    :raises ConfigError: a velocity that leaves no measured part within the stroke.
    """
    low, high = stroke[0] + MARGIN, stroke[1] - MARGIN
    if not low < start < high:
        raise ConfigError(
            _OWNER, "stroke", f"a stroke with the start {start:g} m inside it, got {stroke}"
        )
    # the sweep keeps SWEEP_INSET from the low end, inside what the map's settled parts cover
    bottom = low + SWEEP_INSET if map_velocity > 0.0 else low
    span = high - bottom
    runs = [Run(-move_velocity, start - bottom, "move")] if start > bottom else []
    if start < bottom:
        runs = [Run(move_velocity, bottom - start, "move")]
    for v in velocities:
        v = check_number(_OWNER, "velocities", v, "m/s", above=0.0)
        needed = run_distance(
            v, acceleration, settle_time_s, settle_distance, measure_time, measure_distance
        )
        distance = min(needed, span)
        shortest = 2.0 * v * v / acceleration + v * settle_time(v, settle_time_s, settle_distance)
        if distance <= shortest + 0.05 * v:  # less than 50 ms measured
            raise ConfigError(
                _OWNER, "velocities",
                f"velocities whose run fits the {span:.3g} m stroke with a = {acceleration:g} "
                f"m/s^2 and a measured part, got {v:g} m/s",
            )  # fmt: skip
        runs += [Run(v, distance), Run(-v, distance)]
    if map_velocity > 0.0:
        runs.append(Run(-move_velocity, SWEEP_INSET, "move"))
        runs += [Run(map_velocity, high - low, "map"), Run(-map_velocity, high - low, "map")]
    return runs


def position_holds(
    positions: Sequence[float],
    rest: float,
    *,
    start: float = 0.0,
    velocity: float = 0.02,
    acceleration: float = 0.5,
) -> tuple[list[Run], list[float]]:
    """Rests of ``rest`` [s] at each of ``positions`` [m], joined by runs at ``velocity``
    [m/s] (from ``start``); also the time [s] each rest begins, in order."""
    runs: list[Run] = []
    starts: list[float] = []
    t, x = 0.0, start
    for p in positions:
        d = p - x
        if d != 0.0:
            ramp = 2.0 * velocity / acceleration
            v = velocity
            if abs(d) <= ramp * v:  # a short move: a lower velocity
                v = math.sqrt(abs(d) * acceleration) * 0.9
                ramp = 2.0 * v / acceleration
            runs.append(Run(math.copysign(v, d), abs(d), "move"))
            t += 2.0 * ramp + (abs(d) - ramp * v) / v
        runs.append(Run(0.0, rest, "rest"))
        starts.append(t)
        t += rest
        x = p
    return runs, starts
