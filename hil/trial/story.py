"""The events a trial logs on ``/log`` (:mod:`hil.recording.log_topic`) that frames do not
carry: its start, its end and how it ended, the warnings issued while it ran; a realtime
trial's pre-flight (or that it was skipped) and what the host granted its loop. Both engines log
them; the bus engine's EMCY frames and power-state changes come from its frames
(:class:`hil.recording.pdo_decoder.FrameDecoder`), the direct engine's from its drive.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Final, Protocol, TextIO

from hil.recording.log_topic import LogEntry, LogLevel
from hil.recording.run_summary import OutcomeKind, RunOutcome
from hil.trial.preflight import Preflight
from hil.trial.prepare import PreparedTrial
from hil.trial.realtime_host import HostSetup

__all__ = ["end_entries", "host_entry", "logged_warnings", "preflight_entry", "start_entry"]

PREFLIGHT_SKIPPED: Final = (
    "realtime pre-flight skipped (--skip-realtime-preflight): this host's timing was not "
    "measured; the trial may miss its deadlines"
)


class Ended(Protocol):
    """What :func:`end_entries` reads of a :class:`hil.trial.runner.TrialResult`."""

    @property
    def outcome(self) -> RunOutcome: ...
    @property
    def wall_time(self) -> float: ...
    @property
    def lost_feedback(self) -> int: ...
    @property
    def missed_deadlines(self) -> int: ...
    @property
    def dropped_records(self) -> int: ...
    @property
    def truth_malformed(self) -> int: ...


def start_entry(trial: PreparedTrial, engine: str) -> LogEntry:
    """The trial starts: its name, engine, mode, rate and length."""
    spec, plan = trial.spec, trial.plan
    return LogEntry(
        time.time_ns(),
        LogLevel.INFO,
        f"trial {spec.name} started: engine {engine}, mode {spec.mode.value}, "
        f"{plan.rate:g} Hz, {plan.cycles} cycles, plant {spec.plant}, "
        f"compensator {spec.compensator_kind or 'none'}",
    )


def preflight_entry(preflight: Preflight | None) -> LogEntry:
    """The realtime pre-flight's line (INFO), or that it was skipped (WARNING)."""
    if preflight is None:
        return LogEntry(time.time_ns(), LogLevel.WARNING, PREFLIGHT_SKIPPED)
    level = LogLevel.INFO if preflight.holds else LogLevel.ERROR
    return LogEntry(time.time_ns(), level, preflight.line())


def host_entry(host: HostSetup) -> LogEntry:
    """What the host granted the realtime loop (refusals included: they are the normal case
    without root)."""
    return LogEntry(time.time_ns(), LogLevel.INFO, host.line())


_LEVELS = {
    OutcomeKind.COMPLETED: LogLevel.INFO,
    OutcomeKind.STOPPED: LogLevel.WARNING,
    OutcomeKind.ABORTED: LogLevel.ERROR,
    OutcomeKind.FAULT: LogLevel.ERROR,
    OutcomeKind.UNFINISHED: LogLevel.ERROR,
}


def end_entries(result: Ended) -> list[LogEntry]:
    """The trial ended: how (:meth:`RunOutcome.describe`: completed INFO, stopped by the
    operator WARNING, aborted or a drive fault and why ERROR), and what went wrong on the way
    (lost feedback, missed deadlines, dropped records: WARNING)."""
    now = time.time_ns()
    outcome = result.outcome
    entries = []
    counts = (
        (result.lost_feedback, "cycles without fresh feedback"),
        (result.missed_deadlines, "missed deadlines"),
        (result.dropped_records, "records dropped by the recorder"),
        (result.truth_malformed, "malformed truth records"),
    )
    for count, what in counts:
        if count:
            entries.append(LogEntry(now, LogLevel.WARNING, f"{count} {what}"))
    message = f"trial ended: {outcome.describe()} (cycles ran {result.wall_time:.3f} s)"
    entries.append(LogEntry(now, _LEVELS[outcome.kind], message))
    return entries


@contextmanager
def logged_warnings(log: Callable[[LogEntry], object]) -> Iterator[None]:
    """Inside: every warning shown is also given to ``log`` as an entry, when it is issued
    (its time on the timeline) and in the thread that issues it; it is shown as Python shows
    it, at once. The warning filters and ``warnings.showwarning`` are restored on leaving."""
    show = warnings.showwarning

    def show_and_log(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        log(
            LogEntry(
                time.time_ns(),
                LogLevel.WARNING,
                f"{category.__name__}: {message}",
                "warnings",
                str(filename),
                int(lineno),
            )
        )
        show(message, category, filename, lineno, file, line)

    with warnings.catch_warnings():
        warnings.showwarning = show_and_log
        yield
