"""A user's position profile from a CSV file, interpolated by a C2 cubic spline.

File format: two columns, time [s] and position [m], comma separated, one sample a row; an
optional header row ``time,position`` (case and surrounding blanks ignored); blank lines are
skipped. At least 4 data rows, finite numbers, strictly increasing time. Times are taken
relative to the first row (the reference starts at t = 0 and lasts t_last - t_first).

Every problem is a one-line :class:`~kernel.errors.ConfigError` whose source is the file and whose
key is the row (the line number in the file, 1 = first line), e.g.
``path.csv: 'row 7': time strictly greater than 0.3 s (row 6), got 0.3``.

The spline (:class:`scipy.interpolate.CubicSpline`) has continuous position, velocity and
acceleration. End conditions (``ends``):

- ``"clamped"`` (default): zero velocity at the first and last sample, so the reference starts
  from rest and the hold outside the file's span (at rest at the end positions) is C1;
- ``"natural"``: zero acceleration at both ends (the end velocities are free; holding at rest
  outside the span then steps the velocity).

The spline is converted once to per-interval polynomial coefficients and evaluated in plain
Python, which is much faster per call than the scipy object in a control loop.
"""

from __future__ import annotations

import bisect
import csv
import math
import os
from collections.abc import Iterator
from typing import Literal

import numpy as np

from hil.reference.base import Reference, ReferenceSample
from kernel.errors import ConfigError

MIN_ROWS = 4
ENDS = ("clamped", "natural")
Ends = Literal["clamped", "natural"]
_HEADER = ("time", "position")


def _rows(source: str, lines: Iterator[str]) -> Iterator[tuple[int, list[str]]]:
    reader = csv.reader(lines)
    try:
        for row in reader:
            if row and any(cell.strip() for cell in row):
                yield reader.line_num, row
    except csv.Error as err:
        raise ConfigError(source, f"row {reader.line_num}", f"valid CSV ({err})") from err


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _number(source: str, line: int, cell: str, what: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise ConfigError(source, f"row {line}", f"a number for {what}, got {cell!r}") from None
    if not math.isfinite(value):
        raise ConfigError(source, f"row {line}", f"a finite number for {what}, got {cell!r}")
    return value


def read_profile(path: str | os.PathLike[str]) -> tuple[list[float], list[float]]:
    """Read and check a ``time,position`` CSV file; return (times [s], positions [m]).

    The times are returned as read (not shifted). Raises :class:`ConfigError` naming the file
    and the row for every problem.
    """
    source = os.fspath(path)
    times: list[float] = []
    positions: list[float] = []
    last_line = 0
    first = True
    try:
        with open(source, encoding="utf-8-sig", newline="") as handle:
            for line, row in _rows(source, handle):
                last_line = line
                cells = [cell.strip() for cell in row]
                if len(cells) != 2:
                    raise ConfigError(
                        source,
                        f"row {line}",
                        f"2 columns (time [s], position [m]), got {len(cells)}",
                    )
                if first:
                    first = False
                    if tuple(c.lower() for c in cells) == _HEADER:
                        continue
                    if not all(_is_number(c) for c in cells):
                        raise ConfigError(
                            source,
                            f"row {line}",
                            f"the header 'time,position' or two numbers, got {','.join(cells)!r}",
                        )
                t = _number(source, line, cells[0], "time [s]")
                x = _number(source, line, cells[1], "position [m]")
                if times and not t > times[-1]:
                    raise ConfigError(
                        source,
                        f"row {line}",
                        f"time strictly greater than {times[-1]!r} s (the previous row), "
                        f"got {cells[0]!r}",
                    )
                times.append(t)
                positions.append(x)
    except OSError as err:
        raise ConfigError(source, "file", f"a readable CSV file ({err.strerror})") from err
    except UnicodeDecodeError as err:
        raise ConfigError(source, "file", f"UTF-8 text ({err.reason})") from err
    if len(times) < MIN_ROWS:
        raise ConfigError(
            source,
            f"row {last_line + 1}",
            f"at least {MIN_ROWS} data rows (time [s], position [m]), "
            f"the file ends after {len(times)}",
        )
    return times, positions


class CsvReference(Reference):
    """A cubic-spline reference through the samples of a ``time,position`` CSV file.

    :param path: the CSV file (see the module docstring for the format and the errors).
    :param ends: ``"clamped"`` (zero end velocity, default) or ``"natural"`` (zero end
        acceleration).

    ``sample(t)`` uses t relative to the file's first time; before 0 and after ``duration`` it
    holds the first / last position at rest.
    """

    __slots__ = ("_c", "_duration", "_knots", "_x_end", "_x_start", "ends", "path")

    def __init__(self, path: str | os.PathLike[str], ends: Ends = "clamped") -> None:
        source = os.fspath(path)
        if ends not in ENDS:
            raise ConfigError("CsvReference", "ends", f"one of {', '.join(ENDS)}, got {ends!r}")
        times, positions = read_profile(source)
        t = np.asarray(times, dtype=float) - times[0]
        from scipy.interpolate import CubicSpline  # here: it takes long to import

        spline = CubicSpline(t, np.asarray(positions, dtype=float), bc_type=ends)
        self.path = source
        self.ends: Ends = ends
        self._knots: list[float] = [float(v) for v in t[:-1]]
        # c[k] = (c3, c2, c1, c0) of interval k: x = ((c3 d + c2) d + c1) d + c0, d = t - t_k
        coeffs = np.asarray(spline.c, dtype=float)
        self._c: list[tuple[float, float, float, float]] = [
            (float(a), float(b), float(c), float(d))
            for a, b, c, d in zip(coeffs[0], coeffs[1], coeffs[2], coeffs[3], strict=True)
        ]
        self._duration = float(t[-1])
        self._x_start = positions[0]
        self._x_end = positions[-1]

    @property
    def duration(self) -> float:
        """t_last - t_first [s]."""
        return self._duration

    def largest_acceleration(self, step: float) -> float:
        """The spline's largest |acceleration| [m/s^2], whatever ``step``: linear on each
        interval, so at a knot."""
        peak = 0.0
        for (c3, c2, _, _), start, end in zip(
            self._c, self._knots, [*self._knots[1:], self._duration], strict=True
        ):
            peak = max(peak, abs(2.0 * c2), abs(6.0 * c3 * (end - start) + 2.0 * c2))
        return peak

    def sample(self, t: float) -> ReferenceSample:
        """The spline's position [m], velocity [m/s] and acceleration [m/s^2] at ``t`` [s]."""
        if t < 0.0:
            return ReferenceSample(t, self._x_start, 0.0, 0.0)
        if t > self._duration:
            return ReferenceSample(t, self._x_end, 0.0, 0.0)
        k = max(0, bisect.bisect_right(self._knots, t) - 1)
        c3, c2, c1, c0 = self._c[k]
        d = t - self._knots[k]
        return ReferenceSample(
            t,
            ((c3 * d + c2) * d + c1) * d + c0,
            (3.0 * c3 * d + 2.0 * c2) * d + c1,
            6.0 * c3 * d + 2.0 * c2,
        )
