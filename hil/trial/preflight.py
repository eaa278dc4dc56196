"""Before a realtime trial: can this host wake a cycle loop on time at the trial's rate?

The pre-flight waits for ``rate x seconds`` deadlines one period apart, as the realtime loop
waits for its SYNC deadlines (:func:`hil.link.cyclic.wait_until`: asleep as the bus's receive
sleeps when no frame comes, the last :data:`hil.link.mode.SPIN` spinning on the clock), with
the thread set up as the loop's will be (:func:`hil.trial.realtime_host.realtime_host`), and
measures each wake-up's lateness: the time from the deadline to the wait's return.

**The criterion.** A rate holds when nine wake-ups in ten (the 90th percentile) are late by
at most :data:`LATE_FRACTION` of the period (those cycles keep three quarters of it: the
feedback window, which closes at 0.7 of the period, stays nearly half open for the drive's
answer) and the latest by at most :data:`STALL_PERIODS` periods (a
longer stall loses cycles in a row: stale feedback, an old command on the drive). The 90th
percentile, not the 99th: a one-second measurement at a modest rate has a few hundred
samples or fewer, where the 99th is the latest one again, and a shared host's occasional
stall of a few milliseconds (which the second limit judges) would decide the typical case.
A rate that fails is refused, with the highest rate of the 1-2-5 ladder below it that held
when measured the same way (a shorter measurement, :data:`CONFIRM_FRACTION` of the time).

The pre-flight measures the host, not the trial: the trial's own work in each cycle (the
drive's answer, the controller, the recording) comes on top, and the recording's deadline
statistics (:mod:`hil.trial.deadlines`) say how the trial itself held its rate.
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Final

from hil.analysis.metrics import percentile
from hil.link.cyclic import SPIN, wait_until
from hil.trial.realtime_host import HostSetup, realtime_host, scheduled
from kernel.errors import BenchError

__all__ = [
    "CONFIRM_FRACTION",
    "LATE_FRACTION",
    "PREFLIGHT_SECONDS",
    "STALL_PERIODS",
    "Lateness",
    "Preflight",
    "RealtimeRefusedError",
    "check_host",
    "holds",
    "ladder_below",
    "measure_lateness",
    "run_preflight",
]

PREFLIGHT_SECONDS: Final = 1.0
"""[s] how long the pre-flight measures at the trial's rate."""
LATE_FRACTION: Final = 0.25
"""The 90th percentile of the late wake-ups may be this fraction of the period."""
STALL_PERIODS: Final = 2.0
"""The latest wake-up may be this many periods late."""
CONFIRM_FRACTION: Final = 0.25
"""Each lower rate tried after a refusal is measured this fraction of the time (and at least
:data:`MIN_CONFIRM_CYCLES` cycles)."""
MIN_CONFIRM_CYCLES: Final = 20
LOWEST_RATE: Final = 10.0
"""[Hz] the ladder of lower rates ends here."""


class RealtimeRefusedError(BenchError, RuntimeError):
    """The pre-flight refused a realtime rate (the message gives one that held)."""


@dataclass(frozen=True)
class Lateness:
    """How late the wake-ups of a measurement came: nearest-rank percentiles [s] of the time
    from each deadline to the wait's return, over ``cycles`` deadlines."""

    cycles: int
    p50_s: float
    p90_s: float
    p99_s: float
    max_s: float

    @classmethod
    def of(cls, late: Sequence[float]) -> Lateness:
        """From the samples [s] (NaN figures without any)."""
        top = max(late) if late else math.nan
        p50, p90, p99 = (percentile(late, q) for q in (50.0, 90.0, 99.0))
        return cls(len(late), p50, p90, p99, top)

    def text(self) -> str:
        """``p50 1.2 µs, p90 3 µs, p99 40 µs, max 2.1 ms``."""
        return (
            f"p50 {_time(self.p50_s)}, p90 {_time(self.p90_s)}, p99 {_time(self.p99_s)}, "
            f"max {_time(self.max_s)}"
        )


def _time(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "n/a"
    return f"{seconds * 1e3:.3g} ms" if seconds >= 1e-3 else f"{seconds * 1e6:.3g} µs"


def holds(rate: float, lateness: Lateness) -> bool:
    """The criterion (see the module): p90 within :data:`LATE_FRACTION` of the period and the
    latest within :data:`STALL_PERIODS` periods. No measurement holds nothing."""
    period = 1.0 / rate
    return (
        lateness.cycles > 0
        and lateness.p90_s <= LATE_FRACTION * period
        and lateness.max_s <= STALL_PERIODS * period
    )


def ladder_below(rate: float, lowest: float = LOWEST_RATE) -> list[float]:
    """The 1-2-5 rates [Hz] below ``rate`` down to ``lowest``, highest first."""
    rates = []
    decade = 10.0 ** math.floor(math.log10(rate))
    while decade >= lowest / 10.0:
        rates += [m * decade for m in (5.0, 2.0, 1.0)]
        decade /= 10.0
    return [r for r in rates if lowest <= r < rate]


def _idle_wait(timeout: float) -> None:
    """Sleep as a bus's receive sleeps when no frame is waiting (in ``select``)."""
    select.select([], [], [], timeout)


def measure_lateness(
    rate: float,
    cycles: int,
    *,
    clock: Callable[[], float] = time.perf_counter,
    idle: Callable[[float], object] = _idle_wait,
    spin: float = SPIN,
) -> Lateness:
    """Wait for ``cycles`` deadlines one period apart and measure how late each wake-up came;
    a deadline already passed when the last wait returned is skipped, as the loop skips the
    cycles it lost."""
    period = 1.0 / rate
    late = [0.0] * cycles
    deadline = clock() + period
    for k in range(cycles):
        wait_until(deadline, clock, idle, spin)
        now = clock()
        late[k] = now - deadline
        deadline += period
        if now > deadline:
            deadline += math.ceil((now - deadline) / period) * period
    return Lateness.of(late)


@dataclass(frozen=True)
class Preflight:
    """A pre-flight's outcome: the rate asked for [Hz], how long it measured [s], the late
    wake-ups there, whether it holds, and (refused) the highest lower rate that held with its
    measurement (None: none down to :data:`LOWEST_RATE`); the host set-up it ran with."""

    rate_hz: float
    seconds: float
    lateness: Lateness
    holds: bool
    host: HostSetup
    held_rate_hz: float | None = None
    held_lateness: Lateness | None = None

    @property
    def verdict(self) -> str:
        return "holds" if self.holds else "refused"

    def line(self) -> str:
        """One line: the verdict, the measurement and the limits; refused, the rate that held."""
        period = 1.0 / self.rate_hz
        limits = f"limits p90 {_time(LATE_FRACTION * period)}, max {_time(STALL_PERIODS * period)}"
        measured = f"late wake-ups {self.lateness.text()} over {self.seconds:g} s ({limits})"
        if self.holds:
            return f"realtime pre-flight: this host holds {self.rate_hz:g} Hz: {measured}"
        if self.held_rate_hz is None or self.held_lateness is None:
            held = f"no rate from {LOWEST_RATE:g} Hz up held"
        else:
            held = (
                f"{self.held_rate_hz:g} Hz held ({self.held_lateness.text()}): "
                f"use --rate {self.held_rate_hz:g}"
            )
        refused = f"realtime pre-flight: this host cannot hold {self.rate_hz:g} Hz"
        return f"{refused} ({measured}); {held}"

    def metadata(self) -> dict[str, str]:
        """The pre-flight part of the recording's ``"realtime"`` metadata record."""
        return {
            "preflight_verdict": self.verdict,
            "preflight_rate_hz": repr(self.rate_hz),
            "preflight_seconds": repr(self.seconds),
            "preflight_cycles": str(self.lateness.cycles),
            "preflight_late_p50_s": repr(self.lateness.p50_s),
            "preflight_late_p90_s": repr(self.lateness.p90_s),
            "preflight_late_p99_s": repr(self.lateness.p99_s),
            "preflight_late_max_s": repr(self.lateness.max_s),
        }


def run_preflight(rate: float, seconds: float = PREFLIGHT_SECONDS) -> Preflight:
    """Measure ``rate`` [Hz] for ``seconds``; refused, walk down the ladder to a rate that
    holds (each with the scheduling a loop at that rate gets, in the same set-up otherwise).
    Never raises for a refusal (see :func:`check_host`)."""
    with realtime_host(rate) as host:
        lateness = measure_lateness(rate, max(1, round(rate * seconds)))
        if holds(rate, lateness):
            return Preflight(rate, seconds, lateness, True, host)
        for lower in ladder_below(rate):
            n = max(MIN_CONFIRM_CYCLES, round(lower * seconds * CONFIRM_FRACTION))
            with ExitStack() as stack:
                scheduled(stack, lower)
                tried = measure_lateness(lower, n)
            if holds(lower, tried):
                return Preflight(rate, seconds, lateness, False, host, lower, tried)
    return Preflight(rate, seconds, lateness, False, host)


def check_host(rate: float, seconds: float = PREFLIGHT_SECONDS) -> Preflight:
    """:func:`run_preflight`; a refusal raises :class:`RealtimeRefusedError` with its line."""
    result = run_preflight(rate, seconds)
    if not result.holds:
        raise RealtimeRefusedError(result.line())
    return result
