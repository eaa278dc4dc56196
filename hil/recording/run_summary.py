"""The ``"run"`` metadata record of a trial's recording: what the run came to (cycles, wall
time, real-time factor, lost feedback, missed deadlines, how it ended), written when the
recording closes and read back without the trial runner; and a realtime trial's
``"realtime"`` record: the pre-flight's measurement and verdict (:mod:`hil.trial.preflight`),
what the host granted the loop (:mod:`hil.trial.realtime_host`), the deadline statistics
(:mod:`hil.trial.deadlines`).

How a trial ended is its :class:`RunOutcome`: completed (every planned cycle ran), stopped by
the operator (SIGINT or SIGTERM, at a cycle boundary or during start-up), aborted (the trial
ended itself: a controller-side trip, lost feedback, the emulated drive died, ...), a drive
fault (with the EMCY code and what it means), or unfinished: a recording without a ``"run"``
record, whose controller was killed or whose file was cut short. Only a completed trial is
ever called complete: a trial that ran 0 cycles never is.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Final

from protocols.emcy_meaning import emcy_meaning, emcy_text

__all__ = [
    "REALTIME_METADATA",
    "RUN_METADATA",
    "OutcomeKind",
    "RunOutcome",
    "recorded_outcome",
    "recorded_real_time_factor",
    "trial_outcome",
]

RUN_METADATA: Final = "run"
"""Name of the metadata record."""
REALTIME_METADATA: Final = "realtime"
"""Name of a realtime trial's record (none in lockstep)."""


class OutcomeKind(StrEnum):
    """How a trial ended (the ``outcome`` of its ``"run"`` record)."""

    COMPLETED = "completed"
    STOPPED = "stopped"
    ABORTED = "aborted"
    FAULT = "fault"
    UNFINISHED = "unfinished"


_HEADLINE: Final = {
    OutcomeKind.COMPLETED: "completed",
    OutcomeKind.STOPPED: "STOPPED by the operator",
    OutcomeKind.ABORTED: "ABORTED",
    OutcomeKind.FAULT: "DRIVE FAULT",
    OutcomeKind.UNFINISHED: "UNFINISHED",
}

_EMCY_IN_TEXT: Final = re.compile(r"EMCY 0x([0-9A-Fa-f]{4})")
"""How the links name a fault's EMCY code in their text (``drive faulted (..., EMCY 0x8612)``):
read from the records written before the outcome was."""


@dataclass(frozen=True)
class RunOutcome:
    """How a trial ended.

    :param kind: completed, stopped, aborted, fault or unfinished.
    :param reason: why, one line: the abort's or fault's text (several joined by ``; ``), what
        went wrong while stopping; empty for a clean completion or stop.
    :param stopped_by: the signal that stopped it (``"SIGINT"``, ``"SIGTERM"``), or what asked
        for the stop (``"sweep stopped"``); empty unless stopped.
    :param cycles: cycles run (None: unknown, no run record).
    :param planned_cycles: cycles the trial was to run (None: unknown).
    :param emcy_code: the EMCY error code of the (first) drive fault, None if none is known.
    """

    kind: OutcomeKind
    reason: str = ""
    stopped_by: str = ""
    cycles: int | None = None
    planned_cycles: int | None = None
    emcy_code: int | None = None

    @property
    def completed(self) -> bool:
        return self.kind is OutcomeKind.COMPLETED

    @property
    def emcy(self) -> str:
        """``0x8612 position limit (...)``, empty without a code."""
        return "" if self.emcy_code is None else emcy_text(self.emcy_code)

    @property
    def emcy_meaning(self) -> str:
        """What the fault's EMCY code means (``position limit (...)``), empty without one."""
        return "" if self.emcy_code is None else emcy_meaning(self.emcy_code)

    def describe(self) -> str:
        """One line for humans: ``STOPPED by the operator (SIGINT) after 724 of 5000 cycles``,
        ``DRIVE FAULT after 812 of 7500 cycles: EMCY 0x8612 position limit (...); node 1: ...``."""
        text = _HEADLINE[self.kind]
        if self.stopped_by:
            text += f" ({self.stopped_by})"
        if self.cycles is not None and self.planned_cycles is not None:
            joint = ":" if self.completed else " after"
            text += f"{joint} {self.cycles} of {self.planned_cycles} cycles"
        elif self.cycles is not None:
            text += f" after {self.cycles} cycles"
        details = [f"EMCY {self.emcy}"] if self.emcy_code is not None else []
        details += [self.reason] if self.reason else []
        return f"{text}: {'; '.join(details)}" if details else text

    def metadata(self) -> dict[str, str]:
        """The outcome's keys of the ``"run"`` record."""
        return {
            "outcome": self.kind.value,
            "outcome_reason": self.reason,
            "stopped_by": self.stopped_by,
            "emcy_code": "" if self.emcy_code is None else f"0x{self.emcy_code:04X}",
            "emcy_meaning": self.emcy_meaning,
        }


def trial_outcome(
    *,
    cycles: int,
    planned_cycles: int,
    aborted: str = "",
    problems: Sequence[str] = (),
    stopped: bool = False,
    stopped_by: str = "",
    fault_codes: Sequence[int] = (),
    faulted: bool = False,
) -> RunOutcome:
    """How a trial ended, from what its runner knows when its cycles end: ``faulted`` (a drive
    was in FAULT; ``fault_codes`` its EMCY codes), ``aborted`` (why the cycles ended on their
    own), ``stopped`` (the stop was asked for; ``stopped_by`` says who) and ``problems`` (what
    failed on the way out: a drive not disabled, the emulated drive's exit). A fault before an
    abort, before a stop, before a completion (every planned cycle, at least one, and a clean
    way out); the problems are the reason of any of them, and alone an abort."""
    code = fault_codes[0] if fault_codes else None

    def ended(kind: OutcomeKind, why: str, by: str = "") -> RunOutcome:
        return RunOutcome(kind, why, by, cycles, planned_cycles, code)

    reason = "; ".join(p for p in (aborted, *problems) if p)
    if faulted or fault_codes:
        return ended(OutcomeKind.FAULT, reason)
    if aborted:
        return ended(OutcomeKind.ABORTED, reason)
    if stopped and cycles < planned_cycles:
        return ended(OutcomeKind.STOPPED, reason, stopped_by or "stop asked")
    if reason:
        return ended(OutcomeKind.ABORTED, reason)
    if 0 < cycles == planned_cycles:
        return ended(OutcomeKind.COMPLETED, "")
    why = f"the cycles ended after {cycles} of {planned_cycles} without a recorded reason"
    return ended(OutcomeKind.ABORTED, why)


def _int(run: Mapping[str, str], key: str) -> int | None:
    try:
        return int(run[key])
    except (KeyError, ValueError):
        return None


def _code(text: str) -> int | None:
    try:
        return int(text, 16) if text else None
    except ValueError:
        return None


def recorded_outcome(metadata: Mapping[str, Mapping[str, str]]) -> RunOutcome:
    """How the recorded trial ended, from its ``"run"`` record: unfinished without one (its
    controller was killed, or the file was cut before the record); for a record written
    before outcomes were (no ``outcome`` key), judged from its cycles and abort text."""
    run = metadata.get(RUN_METADATA)
    if run is None:
        return RunOutcome(
            OutcomeKind.UNFINISHED,
            "no run record: the trial did not end here (its controller was killed, or the "
            "file was cut short)",
        )
    cycles, planned = _int(run, "cycles"), _int(run, "planned_cycles")
    try:
        kind = OutcomeKind(run["outcome"])
    except (KeyError, ValueError):
        aborted = run.get("aborted", "")
        codes = [int(c, 16) for c in _EMCY_IN_TEXT.findall(aborted)]
        return trial_outcome(
            cycles=cycles or 0,
            planned_cycles=planned or 0,
            aborted=aborted,
            stopped=not aborted,  # an older run stopped early only by the operator
            stopped_by="not recorded",
            fault_codes=codes,
            faulted="drive faulted" in aborted,
        )
    if kind is OutcomeKind.COMPLETED and not (cycles and cycles == planned):
        # a record that says so of a run without every cycle (or none) is not believed
        why = f"recorded as completed with {cycles} of {planned} cycles"
        return RunOutcome(OutcomeKind.ABORTED, why, "", cycles, planned)
    return RunOutcome(
        kind,
        run.get("outcome_reason", ""),
        run.get("stopped_by", ""),
        cycles,
        planned,
        _code(run.get("emcy_code", "")),
    )


def recorded_real_time_factor(metadata: Mapping[str, Mapping[str, str]]) -> float:
    """The real-time factor a recording's ``"run"`` record gives (NaN if it gives none)."""
    try:
        return float(metadata[RUN_METADATA]["real_time_factor"])
    except (KeyError, ValueError):
        return math.nan
