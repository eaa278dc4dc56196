"""How a cyclic master paces its cycles (a module of its own: trial files name it, and reading
one must not load the bus)."""

from __future__ import annotations

from enum import StrEnum
from typing import Final

__all__ = ["SPIN", "Mode"]

SPIN: Final = 0.002
"""[s] the last part of each realtime wait, spent polling the clock instead of sleeping (sleep
is too coarse); the realtime host set-up and pre-flight (:mod:`hil.trial.realtime_host`) count
on it without loading the bus."""


class Mode(StrEnum):
    """How cycles are paced: ``lockstep`` (the next SYNC once the cycle is done) or
    ``realtime`` (SYNC on the wall clock every period)."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"
