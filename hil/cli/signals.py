"""The operator's stop of a command that runs trials, and the exit status that follows.

:func:`operator_stop` turns SIGINT (Ctrl-C) and SIGTERM into a :class:`hil.stop.StopFlag` (its
reason the signal's name) from the moment it is called, the command's first line, before
anything starts: a signal during the start-up is never lost (the runner checks the flag between
its steps), and a second one changes nothing (no ``KeyboardInterrupt`` inside the drive's stop
or the recording's end). The previous handlers come back with :meth:`OperatorStop.release`
(once the trials are over) or when the command ends. The exit status follows the outcome
(:func:`exit_status`): 0 only for a completed trial, 128 + the signal's number for a stop (130
SIGINT, 143 SIGTERM), 1 for an abort, a drive fault or an unfinished run. The commands that run
trials on Dask (sweep, reproduce) take both signals as ``KeyboardInterrupt`` instead
(:func:`interruptible`), which ends Dask's waits, and exit with the signal's status.
"""

from __future__ import annotations

import functools
import signal
from collections.abc import Callable
from types import FrameType
from typing import TYPE_CHECKING, Any, Final, TypeVar

import click

from hil.stop import StopFlag

if TYPE_CHECKING:  # the recording package is loaded once a trial runs, not before the checks
    from hil.recording.run_summary import RunOutcome

__all__ = [
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "OperatorStop",
    "exit_status",
    "interruptible",
    "operator_stop",
    "stop_status",
]

EXIT_FAILED: Final = 1
EXIT_INTERRUPTED: Final = 128 + signal.SIGINT
"""130: the shell's status for a process ended by SIGINT."""

OPERATOR_SIGNALS: Final = (signal.SIGINT, signal.SIGTERM)


class OperatorStop:
    """SIGINT and SIGTERM set :attr:`flag` (reason ``"SIGINT"`` / ``"SIGTERM"``, the first
    signal's) between :meth:`install` and :meth:`release`."""

    def __init__(self) -> None:
        self.flag = StopFlag()  # set by a signal handler: no lock (see hil.stop)
        self._previous: dict[int, Any] = {}

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        self.flag.set(signal.Signals(signum).name)

    def install(self) -> StopFlag:
        if not self._previous:
            self._previous = {sig: signal.signal(sig, self._on_signal) for sig in OPERATOR_SIGNALS}
        return self.flag

    def release(self) -> None:
        """The previous handlers back (a signal from now on is no stop of a trial)."""
        previous, self._previous = self._previous, {}
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def operator_stop(ctx: click.Context) -> OperatorStop:
    """An :class:`OperatorStop` installed now and released when ``ctx`` (the command's click
    context) closes, if not before."""
    stop = OperatorStop()
    stop.install()
    ctx.call_on_close(stop.release)
    return stop


def stop_status(reason: str) -> int:
    """The exit status of a stop asked for by ``reason``: 128 + the signal's number for a
    signal's name, 130 for anything else (a stop is an interruption)."""
    try:
        return 128 + signal.Signals[reason]
    except KeyError:
        return EXIT_INTERRUPTED


def exit_status(outcome: RunOutcome) -> int:
    """0 for a completed trial, :func:`stop_status` for a stopped one, 1 otherwise."""
    from hil.recording.run_summary import OutcomeKind

    if outcome.kind is OutcomeKind.COMPLETED:
        return 0
    if outcome.kind is OutcomeKind.STOPPED:
        return stop_status(outcome.stopped_by)
    return EXIT_FAILED


class _Interrupts:
    """The first SIGINT or SIGTERM raises ``KeyboardInterrupt`` (as Ctrl-C does by default),
    its name kept; the later ones are ignored, so that the points in flight end cleanly: for
    the commands whose waits a ``KeyboardInterrupt`` ends (Dask's)."""

    def __init__(self) -> None:
        self.received = ""
        self._previous: dict[int, Any] = {}

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        if self.received:  # the stop is under way: a second signal must not cut it short
            return
        self.received = signal.Signals(signum).name
        raise KeyboardInterrupt

    def install(self) -> None:
        self._previous = {sig: signal.signal(sig, self._on_signal) for sig in OPERATOR_SIGNALS}

    def release(self) -> None:
        previous, self._previous = self._previous, {}
        for sig, handler in previous.items():
            signal.signal(sig, handler)


F = TypeVar("F", bound=Callable[..., Any])


def interruptible(func: F) -> F:
    """A command that SIGTERM interrupts as Ctrl-C does (``KeyboardInterrupt``), exiting with
    the status of the signal that came first (130 SIGINT, 143 SIGTERM) when the interrupt
    reaches the command (a stopped sweep raises it again once it has kept what finished)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        interrupts = _Interrupts()
        interrupts.install()
        try:
            return func(*args, **kwargs)
        except KeyboardInterrupt:
            raise SystemExit(stop_status(interrupts.received or "SIGINT")) from None
        finally:
            interrupts.release()

    return wrapper  # type: ignore[return-value]
