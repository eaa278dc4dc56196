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
LONGEST = 0.0005
"""[s] the quiet part is never longer (a slow drive makes the loop slow, not deaf)."""


class QuietWindow:
    """The quiet part of each cycle's wait: from :meth:`sync_sent` (told just before the SYNC
    goes out) for ``MARGIN`` times the shortest answer time of the last ``HISTORY`` cycles
    with fresh feedback, at most ``LONGEST``; nothing is quiet until one history is complete.

    An answer time runs from :meth:`sync_sent` to :meth:`feedback_arrived`, which the loop
    calls when it has picked the feedback up, so it includes the pickup: a quiet part that
    once became too long (a whole history of slow answers) makes the answers it delays look
    longer too, and shrinks back by ``1 - MARGIN`` a history. ``clock`` [s]: a monotonic
    clock."""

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
        """The cycle's feedback is in: one more answer time for the history (call it for
        fresh feedback only: a cycle that gave up waiting says nothing about the drive)."""
        answer = self._clock() - self._sync
        if answer < self._shortest:  # (False for NaN: feedback without a SYNC told)
            self._shortest = answer
        self._count += 1
        if self._count == HISTORY:
            shortest = self._shortest
            self._quiet = min(LONGEST, MARGIN * shortest) if math.isfinite(shortest) else 0.0
            self._shortest = math.inf
            self._count = 0

    def quiet(self) -> bool:
        """True while the wait is in its quiet part."""
        return self._clock() < self._until
