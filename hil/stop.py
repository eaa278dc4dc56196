"""A stop request that a signal handler may raise.

``threading.Event.set`` takes a lock; a second signal arriving while the first handler is
inside it runs the handler again in the same thread, which then waits for the lock it holds:
the process hangs (seen with SIGTERM twice in a row to an emulated drive whose runner died).
:class:`StopFlag` is a plain attribute write, safe from a handler and for a loop that polls it.
"""

from __future__ import annotations


class StopFlag:
    """``set()`` from anywhere (a signal handler included); ``is_set()`` from the loop;
    :attr:`reason` is what the first ``set`` said (``"SIGINT"``), for the recording."""

    __slots__ = ("_set", "reason")

    def __init__(self) -> None:
        self._set = False
        self.reason = ""

    def set(self, reason: str = "") -> None:
        if not self._set:
            self.reason = reason
        self._set = True

    def is_set(self) -> bool:
        return self._set


def stop_reason(stop: object) -> str:
    """What asked ``stop`` (any object with ``is_set()``) to stop: its ``reason`` when it has
    one, else empty."""
    reason = getattr(stop, "reason", "")
    return reason if isinstance(reason, str) else ""
