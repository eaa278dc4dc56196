"""How long after a SYNC a lockstep master can work without looking at the bus.

In lockstep the master waits for the drive's answer to each SYNC and spends that wait on the
recording. Work done while waiting delays the answer's pickup by the piece in hand, so the wait
does one small piece at a time and looks at the socket in between. The drive never answers
sooner than it takes to run its cycle, though: for most of that time there is nothing to pick up.
:class:`QuietWindow` learns the shortest answer time of recent cycles and says when the wait is
still well inside it, so that the work can go on there without looking (cheaper: one socket
poll costs about as much as one record written).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

HISTORY = 64
"""Cycles over which the shortest answer time is taken (then it is taken afresh)."""
MARGIN = 0.85
"""Fraction of the shortest answer time that counts as quiet."""


class QuietWindow:
    """The quiet part of each cycle's wait: from the SYNC to ``MARGIN`` times the shortest
    SYNC-to-feedback time of the last ``HISTORY`` cycles (nothing quiet until one history
    is complete). ``clock`` [s] must be the one that times the cycles."""

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self._clock = clock
        self._sync = math.nan  # [s] when this cycle's SYNC went out
        self._until = -math.inf  # [s] end of this cycle's quiet part
        self._quiet = 0.0  # [s] length of the quiet part
        self._shortest = math.inf  # [s] shortest answer of the history being taken
        self._count = 0

    @property
    def quiet_time(self) -> float:
        """Length of the quiet part of a wait [s] (0 until learnt)."""
        return self._quiet

    def sync_sent(self) -> None:
        """A SYNC goes out now: its quiet part begins."""
        self._sync = now = self._clock()
        self._until = now + self._quiet

    def feedback_arrived(self) -> None:
        """The cycle's feedback is in: one more answer time for the history."""
        answer = self._clock() - self._sync
        if answer < self._shortest:
            self._shortest = answer
        self._count += 1
        if self._count == HISTORY:
            self._quiet = MARGIN * self._shortest if math.isfinite(self._shortest) else 0.0
            self._shortest = math.inf
            self._count = 0

    def quiet(self) -> bool:
        """True while the wait is in its quiet part."""
        return self._clock() < self._until
