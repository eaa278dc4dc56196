"""Progress of long work on stderr: one line rewritten in place on a terminal, a line every few
seconds when stderr is piped or a file (so a log shows the work moving, with no bar garbage).

Each line has the work done of the total, the rate and the time still to go. The rate behind
the estimate is measured from the first update on (when the work has started), not from the
object's creation, so a start-up (processes, imports) does not spoil it; the first line comes a
second after the work started.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Final, TextIO

import click

if TYPE_CHECKING:
    from hil.recording.reader import Recording

__all__ = ["PIPED_EVERY_S", "ProgressLine", "duration_text", "read_with_progress", "time_to_go"]

PIPED_EVERY_S: Final = 5.0
"""[s] between two lines when stderr is not a terminal."""
_TERMINAL_EVERY_S: Final = 0.2
"""[s] between two rewrites of the line on a terminal."""
FIRST_S: Final = 1.0
"""[s] before the first report (and the start of the rate behind the estimate)."""


class ProgressLine:
    """``label: 1200/5000 cycles (24 %), 2400 cycles/s, 1.6 s to go``.

    :param label: what is being done (a trial's name, "reading x.mcap").
    :param total: how much there is to do, in ``unit`` (may be changed by :meth:`update`).
    :param every: [s] between two lines when piped (default :data:`PIPED_EVERY_S`).
    :param stream: where to write (default stderr); ``None`` fields are resolved at each line.
    """

    def __init__(
        self,
        label: str,
        total: float,
        unit: str = "",
        *,
        every: float | None = None,
        stream: TextIO | None = None,
    ) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.done = 0.0
        self.failed = 0
        self._stream = stream
        self._terminal = (stream or sys.stderr).isatty()
        self._every = _TERMINAL_EVERY_S if self._terminal else every or PIPED_EVERY_S
        self._start = time.monotonic()
        self._next = math.inf
        self._base: tuple[float, float] | None = None  # (time, done) of the first update
        self._written = False

    def update(self, done: float, total: float | None = None, *, failed: int = 0) -> None:
        """``done`` of ``total`` so far (``failed`` of them failed); writes a line if due."""
        self.done = done
        self.failed = failed
        if total is not None:
            self.total = total
        now = time.monotonic()
        if self._base is None:  # the work has started: the rate is measured from here
            self._base = (now, done)
            self._next = now + FIRST_S
        if now >= self._next and done < self.total:
            self._next = now + self._every
            self._written = True
            self._write(self.line(now))

    def finish(self, *, always: bool = False) -> None:
        """End the line: rewrite it on a terminal, or write the last one when piped, if one
        was written before (or ``always``, when piped: a log then has the rate)."""
        if self._written or (always and not self._terminal):
            self._write(self.line(time.monotonic()), final=True)

    def line(self, now: float) -> str:
        """The progress line at monotonic time ``now``."""
        unit = f" {self.unit}" if self.unit else ""
        share = f"{100.0 * self.done / self.total:.0f} %" if self.total > 0 else ""
        failed = f", {self.failed} failed" if self.failed else ""
        if self.unit == "%":  # a share only: no counts, no rate
            text = f"{self.label}: {share}"
        else:
            share = f" ({share})" if share else ""
            text = f"{self.label}: {self.done:g}/{self.total:g}{unit}{share}{failed}"
        rate = self.rate(now)
        if math.isfinite(rate) and rate > 0.0:
            if self.unit != "%":
                text += f", {_number(rate)}{unit}/s"
            if self.done < self.total:
                text += f", {duration_text((self.total - self.done) / rate)} to go"
        else:
            text += f", {duration_text(now - self._start)} elapsed"
        return text

    def rate(self, now: float) -> float:
        """Work per second since the first update (NaN before the work has moved)."""
        if self._base is None:
            return math.nan
        t0, done0 = self._base
        elapsed = now - t0
        return (self.done - done0) / elapsed if elapsed > 0.0 and self.done > done0 else math.nan

    def _write(self, text: str, *, final: bool = False) -> None:
        stream = self._stream or sys.stderr
        if self._terminal:
            click.echo(f"\r\x1b[K{text}", file=stream, nl=final)
        else:
            click.echo(text, file=stream)


def _number(value: float) -> str:
    return f"{value:.3g}" if value < 100.0 else f"{value:.0f}"


def read_with_progress(path: Path) -> Recording:
    """:func:`hil.recording.reader.read_recording`, with a progress line (in % of the file)
    when the reading takes more than a second."""
    from hil.recording.reader import read_recording

    line = ProgressLine(f"reading {path}", 100.0, "%")
    recording = read_recording(path, progress=lambda fraction: line.update(100.0 * fraction))
    line.finish()
    return recording


def time_to_go(done: float, total: float, elapsed: float) -> str:
    """``, 40 s to go`` at the mean rate so far ("" when nothing is done yet or all is)."""
    if done <= 0 or done >= total or elapsed <= 0.0:
        return ""
    return f", {duration_text((total - done) * elapsed / done)} to go"


def duration_text(seconds: float) -> str:
    """``4.2 s``, ``42 s``, ``3 min 05 s`` or ``2.5 h``."""
    if seconds < 90.0:
        return f"{seconds:.1f} s" if seconds < 10.0 else f"{seconds:.0f} s"
    minutes, secs = divmod(round(seconds), 60)
    return f"{minutes} min {secs:02d} s" if minutes < 90 else f"{minutes / 60.0:.1f} h"
