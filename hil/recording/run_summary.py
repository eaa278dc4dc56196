"""The ``"run"`` metadata record of a trial's recording: what the run came to (cycles, wall
time, real-time factor, lost feedback, missed deadlines, why it aborted), written when the
recording closes and read back without the trial runner; and a realtime trial's
``"realtime"`` record: the pre-flight's measurement and verdict (:mod:`hil.trial.preflight`),
what the host granted the loop (:mod:`hil.trial.realtime_host`), the deadline statistics
(:mod:`hil.trial.deadlines`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Final

__all__ = ["REALTIME_METADATA", "RUN_METADATA", "recorded_real_time_factor"]

RUN_METADATA: Final = "run"
"""Name of the metadata record."""
REALTIME_METADATA: Final = "realtime"
"""Name of a realtime trial's record (none in lockstep)."""


def recorded_real_time_factor(metadata: Mapping[str, Mapping[str, str]]) -> float:
    """The real-time factor a recording's ``"run"`` record gives (NaN if it gives none)."""
    try:
        return float(metadata[RUN_METADATA]["real_time_factor"])
    except (KeyError, ValueError):
        return math.nan
