"""How a realtime trial held its deadlines, for the recording's ``"realtime"`` metadata record:
cycles, missed deadlines, the late wake-ups' percentiles (SYNC time minus its deadline: what
:mod:`hil.trial.preflight` measured beforehand, now with the trial's own work) and the least
slack. Pure: it reads the loop's :class:`hil.link.cyclic.CycleStats`."""

from __future__ import annotations

import math

from hil.link.cyclic import CycleStats
from hil.trial.preflight import Lateness

__all__ = ["deadline_metadata"]


def deadline_metadata(stats: CycleStats) -> dict[str, str]:
    """The deadline part of the ``"realtime"`` record (times in s, ``repr`` of floats)."""
    late = Lateness.of(stats.jitter)
    slack = [s for s in stats.slack if math.isfinite(s)]
    missed = stats.missed_deadlines / stats.cycles if stats.cycles else math.nan
    return {
        "cycles": str(stats.cycles),
        "missed_deadlines": str(stats.missed_deadlines),
        "missed_fraction": repr(missed),
        "late_p50_s": repr(late.p50_s),
        "late_p99_s": repr(late.p99_s),
        "late_max_s": repr(late.max_s),
        "min_slack_s": repr(min(slack) if slack else math.nan),
    }
