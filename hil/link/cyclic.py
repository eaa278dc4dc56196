"""The SYNC producer and cycle loop: lockstep or real time, one or several drives on one bus.

Each cycle: SYNC goes out, every drive answers with its TPDOs, the controller turns the
feedback into commands (force at the nut [N]), the RPDOs carry them (target torque, per mille).
The drives apply those commands at the next SYNC (RPDO transmission type 1).

* **lockstep**: the next SYNC goes out as soon as the cycle's RPDOs are sent. Deterministic and
  as fast as the bus allows; a frame that does not arrive within ``feedback_timeout`` (default
  0.2 s) costs that cycle (the controller sees the last feedback, flagged not fresh) and is
  counted; a frame that comes later is taken before the next SYNC as the latest known values.
* **realtime**: SYNC on the wall clock every ``period``; the feedback wait ends before the next
  deadline; SYNC jitter, slack and missed deadlines are measured.

Nothing here blocks without a bound; ``stop`` (anything with ``is_set()``) ends the loop at a
cycle boundary, so Ctrl-C handled by the caller stops cleanly.

Supervision (:mod:`hil.control.supervisor`, through the controller): a controller that raises
:class:`TripError`, or a ``supervision`` whose :meth:`Supervision.cycle_ended` gives a reason (the
deadlines, real time), ends the cycles: every drive gets its quick stop, SYNC goes on (zero
torque, the quick-stop controlword) until each drive has left QUICK STOP ACTIVE or
``QUICK_STOP_TIME`` passed, and the reason is the run's ``aborted``; disabling is the caller's
(:func:`stop_drives`), as after any run. A drive that faults or falls silent ends the cycles
too: it reacts on its own (or cannot be told), the other drives on the bus get the quick stop.
"""

from __future__ import annotations

import contextlib
import gc
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from hil.link.base import DriveLink, Feedback
from hil.link.mode import SPIN, Mode
from hil.link.port import FramePort
from kernel.errors import ConfigError, LinkError
from kernel.params import check_number
from protocols import codec
from protocols.cia402 import PowerState, holds_quick_stop
from protocols.errors import DecodeError

__all__ = [
    "LOCKSTEP_FEEDBACK_TIMEOUT",
    "MIN_SILENCE",
    "QUICK_STOP_TIME",
    "SPIN",
    "CycleRecord",
    "CycleStats",
    "CyclicMaster",
    "Mode",
    "StopSignal",
    "Supervision",
    "TripError",
    "braking",
    "stop_drives",
    "wait_until",
]

LOCKSTEP_FEEDBACK_TIMEOUT = 0.2
"""[s] how long a lockstep cycle waits for its feedback before counting it lost: far longer
than a loaded machine delays a frame, so that lockstep results do not depend on the load."""


MIN_SILENCE = 0.1
"""[s] the shortest silence of a drive that ends the cycles (see ``max_silent_cycles``)."""


QUICK_STOP_TIME = 0.5
"""[s] of cycles a quick stop after a trip gets to complete before the caller disables."""
QUICK_STOP_WALL_TIME = 2.0
"""[s] of wall time the quick stop's cycles take at most (lockstep cycles are not periods)."""


class StopSignal(Protocol):
    def is_set(self) -> bool: ...


class TripError(Exception):
    """A controller's refusal to command another cycle (a limit of the supervision tripped):
    the message is the one-line reason."""


class Supervision(Protocol):
    """What watches the cycle loop itself (real time: the deadlines)."""

    def cycle_ended(self, k: int, missed: int) -> str:
        """Cycle ``k`` passed ``missed`` deadlines (0: on time): a trip's reason, or empty."""
        ...


@dataclass(frozen=True)
class CycleRecord:
    """One cycle as the master saw it: index, SYNC time [s since start], the feedback per
    drive, the forces sent [N, within each link's limit], slack [s] to the next deadline
    (realtime; NaN in lockstep)."""

    index: int
    sync_time: float
    feedback: tuple[Feedback, ...]
    forces: tuple[float, ...]
    slack: float


Controller = Callable[[int, Sequence[Feedback]], Sequence[float]]
Observer = Callable[[CycleRecord], None]


@dataclass
class CycleStats:
    """What a run cost: cycles run, feedback lost (drive-cycles without fresh feedback),
    missed deadlines (realtime), SYNC jitter samples [s] (realtime: SYNC time minus its
    deadline), wall time [s]."""

    mode: Mode
    period: float
    cycles: int = 0
    lost_feedback: int = 0
    missed_deadlines: int = 0
    jitter: list[float] = field(default_factory=list)
    slack: list[float] = field(default_factory=list)
    wall_time: float = 0.0
    aborted: str = ""
    """Why the run ended before its last cycle on its own (a limit of the supervision tripped,
    a drive faulted or fell silent)."""

    @property
    def cycles_per_second(self) -> float:
        return self.cycles / self.wall_time if self.wall_time > 0 else math.nan

    @property
    def real_time_factor(self) -> float:
        """Simulated time over wall time (lockstep speed-up; about 1 in realtime)."""
        return self.cycles * self.period / self.wall_time if self.wall_time > 0 else math.nan

    def jitter_percentile(self, q: float) -> float:
        """The q-th percentile (0..100) of |SYNC jitter| [s] (NaN without samples)."""
        if not self.jitter:
            return math.nan
        values = sorted(abs(j) for j in self.jitter)
        rank = min(len(values) - 1, max(0, math.ceil(q / 100.0 * len(values)) - 1))
        return values[rank]


class CyclicMaster:
    """Runs cycles over ``links`` (all on ``port``'s bus) at ``period`` [s]."""

    def __init__(
        self,
        port: FramePort,
        links: Sequence[DriveLink],
        *,
        period: float,
        mode: Mode = Mode.LOCKSTEP,
        feedback_timeout: float | None = None,
        sync_cob_id: int = codec.SYNC_COB_ID,
        spin: float = SPIN,
        max_silent_cycles: int | None = None,
    ) -> None:
        check_number("CyclicMaster", "period", period, "s", above=0.0)
        if not links:
            raise ConfigError("CyclicMaster", "links", "at least one drive")
        self.port = port
        self.links = tuple(links)
        self.period = period
        self.mode = Mode(mode)
        if feedback_timeout is None:
            feedback_timeout = LOCKSTEP_FEEDBACK_TIMEOUT
        self.feedback_timeout = feedback_timeout
        self.sync_cob_id = sync_cob_id
        self.spin = spin
        if max_silent_cycles is None:
            # a dead drive ends the run, a slow moment of a shared machine does not: at least
            # 25 cycles and at least 0.1 s of silence (a silent cycle lasts a period in real
            # time, a feedback timeout in lockstep)
            wait = period if self.mode is Mode.REALTIME else feedback_timeout
            max_silent_cycles = max(25, math.ceil(MIN_SILENCE / wait))
        self.max_silent_cycles = max_silent_cycles

    def watchdog_cycles(self) -> int:
        """SYNC-loss limit to configure in the drives for this mode [cycles]: in real time 20
        periods; in lockstep, where the wall-clock period is not the nominal one, 0.25 s and at
        least 10 feedback timeouts."""
        if self.mode is Mode.REALTIME:
            return 20
        wall = max(0.25, 10.0 * self.feedback_timeout)
        return min(65535, math.ceil(wall / self.period))

    def _all_fed(self) -> bool:
        return all(link.has_feedback() for link in self.links)

    def run(
        self,
        controller: Controller,
        cycles: int,
        *,
        stop: StopSignal | None = None,
        observer: Observer | None = None,
        before_sync: Callable[[int], None] | None = None,
        supervision: Supervision | None = None,
        cycles_ended: Callable[[], None] | None = None,
    ) -> CycleStats:
        """Run up to ``cycles`` cycles (fewer if ``stop`` is set or a limit trips); return the
        statistics. ``before_sync(k)`` is told each cycle's index before its SYNC goes out;
        ``supervision`` how many deadlines each cycle passed (real time); ``cycles_ended()``
        is told when the last cycle is over, before a trip's quick stop (whose frames are
        then no cycle's)."""
        stats = CycleStats(self.mode, self.period)
        realtime = self.mode is Mode.REALTIME
        collecting = gc.isenabled()
        # lockstep: the young generations are still collected, but a full pass no longer walks
        # every object of the set-up (tens of milliseconds each); unless the caller froze some
        freezing = not realtime and collecting and gc.get_freeze_count() == 0
        if realtime and collecting:
            # a collection pass costs milliseconds: none inside the cycles (and none here
            # either: the drives' SYNC watchdogs run from the moment they were enabled)
            gc.disable()
        elif freezing:
            gc.freeze()
        try:
            stopping, reacting = self._loop(
                controller, cycles, stats, stop, observer, before_sync, supervision
            )
            if cycles_ended is not None:
                cycles_ended()
            if stopping or reacting:
                self._quick_stop(stopping, reacting)
        finally:
            if realtime and collecting:
                gc.enable()
            elif freezing:
                gc.unfreeze()
        self.port.drain()
        return stats

    def _loop(
        self,
        controller: Controller,
        cycles: int,
        stats: CycleStats,
        stop: StopSignal | None,
        observer: Observer | None,
        before_sync: Callable[[int], None] | None,
        supervision: Supervision | None,
    ) -> tuple[tuple[DriveLink, ...], tuple[DriveLink, ...]]:
        """The cycles; the drives that get a quick stop (a limit tripped: every one; a drive
        faulted or fell silent: the others), none if the cycles ended otherwise (the reason in
        ``stats.aborted``); and the drive in its own fault reaction, if one faulted (cycled
        while it brakes: the SYNC drives its cycle)."""
        clock = self.port.clock
        port, links, period = self.port, self.links, self.period
        realtime = self.mode is Mode.REALTIME
        sync_data = codec.encode_sync()
        # the wait's condition, asked after every frame and every piece of idle work
        all_fed = links[0].has_feedback if len(links) == 1 else self._all_fed
        silent = [0] * len(links)
        late_possible = False  # True once a cycle gave up on a frame that may still come
        start = clock()
        # the deadlines are start + n periods, n an integer: summing the period onto a clock
        # of hours rounds the same way every cycle and drifts (3e-12 s a cycle at 9 h uptime)
        deadline_index = 0
        next_deadline = start
        pending: CycleRecord | None = None  # observed once the next SYNC is out
        tripped: tuple[DriveLink, ...] = ()
        reacting: tuple[DriveLink, ...] = ()
        for k in range(cycles):
            if stop is not None and stop.is_set():
                break
            try:
                if realtime:
                    self._wait_until(next_deadline)
                sync_time = clock()
                if realtime:
                    stats.jitter.append(sync_time - next_deadline)
                if before_sync is not None:
                    before_sync(k)
                if late_possible:
                    # Frames still waiting answer an earlier SYNC (a late TPDO whose cycle
                    # timed out): take them now as the latest known values, so that they
                    # cannot pass for this cycle's answer and delay the feedback by a cycle
                    # from then on.
                    port.drain()
                for link in links:
                    link.begin_cycle()
                port.send(self.sync_cob_id, sync_data)
            except BaseException:  # the bus failed: the cycle that ran is observed all the same
                if pending is not None and observer is not None:
                    observer(pending)
                raise
            if pending is not None and observer is not None:
                observer(pending)  # the previous cycle, while the drives work on this one
            pending = None
            budget = next_deadline + 0.7 * period - clock() if realtime else self.feedback_timeout
            port.wait_for(all_fed, budget)
            feedback = tuple([link.feedback() for link in links])
            stale = sum([not fb.fresh for fb in feedback])
            stats.lost_feedback += stale
            late_possible = late_possible or stale > 0
            problem, culprit = self._problem(feedback, silent)
            if problem:
                # the faulted drive reacts on its own (0x605E), a silent one cannot be told:
                # the other axes of the machine stop, not coast with their torque removed
                stats.aborted = problem
                tripped = tuple(link for i, link in enumerate(links) if i != culprit)
                if links[culprit].fault() is not None:
                    reacting = (links[culprit],)
                break
            # -- supervision: the controller's limits (feedback, force) --------------------
            try:
                forces = controller(k, feedback)
            except TripError as trip:
                stats.aborted, tripped = str(trip), links
                # recorded too: the feedback that tripped, no force sent (the quick stop's zero)
                pending = CycleRecord(k, sync_time - start, feedback, (0.0,) * len(links), math.nan)
                break
            # ------------------------------------------------------------------------------
            sent = tuple([link.send_force(f) for link, f in zip(links, forces, strict=True)])
            slack = math.nan
            behind = 0
            if realtime:
                deadline_index += 1
                next_deadline = start + deadline_index * period
                slack = next_deadline - clock()
                stats.slack.append(slack)
                if slack < 0:
                    stats.missed_deadlines += 1
                    # skip the cycles already lost instead of bursting SYNCs to catch up
                    behind = math.floor(-slack / period) + 1
                    deadline_index += behind - 1
                    next_deadline = start + deadline_index * period
            stats.cycles += 1
            pending = CycleRecord(k, sync_time - start, feedback, sent, slack)
            # -- supervision: the loop's limits (deadlines) ----------------------------------
            if supervision is not None and realtime:
                reason = supervision.cycle_ended(k, behind)
                if reason:
                    stats.aborted, tripped = reason, links
                    break
            # ------------------------------------------------------------------------------
        stats.wall_time = clock() - start
        if pending is not None and observer is not None:
            observer(pending)
        return tripped, reacting

    def _quick_stop(self, links: tuple[DriveLink, ...], reacting: tuple[DriveLink, ...]) -> None:
        """After a trip: each of ``links`` zero torque (in force by one SYNC), then its quick
        stop; then cycles (SYNC, zero torque with the quick-stop controlword, paced as the run
        was) until none of them nor of ``reacting`` (a faulted drive, braking in its fault
        reaction) is still braking (:func:`braking`), ``QUICK_STOP_TIME`` of
        cycles passed or ``QUICK_STOP_WALL_TIME`` of wall time, or no drive answered for
        ``MIN_SILENCE`` (none is braking on these cycles: a late answer or two, which a host
        loaded enough to trip delays past a real-time cycle's wait, is no silence). Best
        effort: a drive that does not answer is left to the caller's disable."""
        port = self.port
        sync_data = codec.encode_sync()
        every = (*links, *reacting)
        # zero torque in force on every drive first (a synchronous RPDO takes effect at the
        # next SYNC): the quick stops' SDOs wait on each drive in turn, 0.5 s on a dead one,
        # and a drive not yet told would keep its last torque meanwhile
        for link in every:
            link.send_force(0.0)
            link.begin_cycle()
        port.send(self.sync_cob_id, sync_data)
        deadline = port.clock() + self.period  # real time: the next SYNC a period on, at least
        for link in links:
            with contextlib.suppress(LinkError):
                link.quick_stop()
        realtime = self.mode is Mode.REALTIME
        wait = 0.7 * self.period if realtime else self.feedback_timeout
        start = answered = port.clock()
        for _ in range(math.ceil(QUICK_STOP_TIME / self.period)):
            if port.clock() - start > QUICK_STOP_WALL_TIME:
                return  # a drive that no longer answers: lockstep would wait a timeout a cycle
            if realtime:
                self._wait_until(deadline)
                deadline = max(deadline + self.period, port.clock())
            for link in every:
                link.begin_cycle()
            port.send(self.sync_cob_id, sync_data)
            port.wait_for(lambda: all(link.has_feedback() for link in every), wait)
            if any(link.has_feedback() for link in every):
                answered = port.clock()
            elif port.clock() - answered >= MIN_SILENCE:
                return  # no drive answers: none is braking on our cycles
            if not any(braking(link.feedback().statusword) for link in every):
                return
            for link in every:
                link.send_force(0.0)

    def _problem(self, feedback: tuple[Feedback, ...], silent: list[int]) -> tuple[str, int]:
        """Why the cycles must stop: a drive faulted, or answered no SYNC for
        ``max_silent_cycles`` cycles in a row; and that drive's place (empty, -1: carry on)."""
        for i, (link, fb) in enumerate(zip(self.links, feedback, strict=True)):
            fault = link.fault()
            if fault is not None:
                return fault, i
            silent[i] = 0 if fb.fresh else silent[i] + 1
            if silent[i] >= self.max_silent_cycles:
                return f"node {link.node_id}: no feedback for {silent[i]} cycles in a row", i
        return "", -1

    def _wait_until(self, deadline: float) -> None:
        """Wait for ``deadline`` [perf_counter s], receiving frames meanwhile."""
        wait_until(deadline, self.port.clock, self.port.poll, self.spin)


def wait_until(
    deadline: float, clock: Callable[[], float], poll: Callable[[float], object], spin: float
) -> None:
    """Wait for ``deadline`` [``clock`` s]: ``poll(timeout)`` (receive frames, or sleep) while
    far, spin on the clock for the last ``spin`` [s] (sleep is too coarse). The realtime loop's
    wait, and what :mod:`hil.trial.preflight` measures."""
    while True:
        remaining = deadline - clock()
        if remaining <= 0:
            return
        if remaining > spin:
            poll(remaining - spin)


def braking(statusword: int) -> bool:
    """True while the drive of ``statusword`` still applies torque: enabled (the master's), in
    its quick stop before it holds (statusword bit 10: 0x605A 5-8 hold once stopped), or in
    its fault reaction (0x605E)."""
    try:
        state = PowerState.from_statusword(statusword)
    except DecodeError:
        return False
    if holds_quick_stop(statusword):
        return False
    return state in (
        PowerState.OPERATION_ENABLED,
        PowerState.QUICK_STOP_ACTIVE,
        PowerState.FAULT_REACTION_ACTIVE,
    )


def stop_drives(links: Sequence[DriveLink]) -> list[str]:
    """Best effort on the way out (also after Ctrl-C or an error): zero torque and disable every
    drive; returns the problems met instead of raising, so every drive gets its chance."""
    problems = []
    for link in links:
        try:
            link.send_force(0.0)
            link.disable()
        except Exception as err:
            problems.append(f"node {link.node_id}: {err}")
    return problems
