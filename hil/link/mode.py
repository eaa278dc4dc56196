"""How a cyclic master paces its cycles (a module of its own: trial files name it, and reading
one must not load the bus)."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["Mode"]


class Mode(StrEnum):
    """How cycles are paced: ``lockstep`` (the next SYNC once the cycle is done) or
    ``realtime`` (SYNC on the wall clock every period)."""

    LOCKSTEP = "lockstep"
    REALTIME = "realtime"
