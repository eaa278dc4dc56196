"""Rigid-body identification by the inverse dynamic model and least squares (IDIM-LS).

The standard method of the drive and robot identification literature (Gautier, Khalil, Janot):
the model F = m a + Fv v + Fc sign(v) + offset is linear in its parameters, so they follow from
ordinary least squares on the sampled record once velocity and acceleration are known:

1. zero-phase low-pass of the position (Butterworth, run forward and backward: filtfilt),
   then central differences for the velocity and the acceleration;
2. the same filter on the force (parallel filtering: both sides of the model see one filter,
   so the equation still holds between the filtered signals);
3. decimation of every column and the force alike (the filter's band is below the decimated
   Nyquist frequency, so keeping every d-th sample aliases nothing);
4. samples near zero velocity are left out (there the force is presliding friction, not
   sign(v) Fc, and the filtered sign is smeared), and so are the filter's start-up transients
   at both ends, and 1.5 / cutoff seconds either side of every reversal (the filtered force's
   Coulomb step is smeared over the filter's response);
5. ordinary least squares, standard errors from the residual variance and (W^T W)^-1.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal, stats

from hil.identify.errors import IdentificationError

__all__ = ["RigidBodyFit", "fit_rigid_body", "read_record_csv"]

FloatArray = NDArray[np.float64]

CUTOFF_FRACTION: Final = 0.05
"""Default low-pass cut-off: this fraction of the sampling rate (125 Hz at 2500 Hz), well above
a positioning motion's bandwidth."""
FILTER_ORDER: Final = 4
STILL_FRACTION: Final = 0.05
"""Samples slower than this fraction of the record's 99th-percentile speed are left out."""
TIME_TOLERANCE: Final = 0.01
"""A time step may differ from the median step by this fraction at most."""
CLIP_RUN: Final = 20
"""This many consecutive samples exactly at the record's extreme force read as a saturated
(clipped) drive: a measured force is noisy, it does not sit on its maximum."""
MIN_ROWS: Final = 20
PARAMETERS: Final = ("mass", "viscous", "coulomb", "offset")


@dataclass(frozen=True)
class RigidBodyFit:
    """F = m a + Fv v + Fc sign(v) + offset fitted by IDIM-LS.

    mass [kg], viscous Fv [N s/m], coulomb Fc [N], offset [N]; ``*_std``: their standard
    errors (from the residual variance; the filtered, decimated residuals are not quite white,
    so they are indicative); ``*_ci``: 95 % confidence intervals (Student t); residual: RMS
    force residual [N]; samples_used: rows of the least-squares system; cutoff [Hz] and
    decimate: the filter and decimation used; inertia_share: RMS of the fitted m a over the RMS
    force on those rows (small: the record hardly accelerates the body, and what the model
    leaves out, Stribeck friction for one, goes into the mass with a small standard error).
    """

    mass: float
    viscous: float
    coulomb: float
    offset: float
    mass_std: float
    viscous_std: float
    coulomb_std: float
    offset_std: float
    mass_ci: tuple[float, float]
    viscous_ci: tuple[float, float]
    coulomb_ci: tuple[float, float]
    offset_ci: tuple[float, float]
    residual: float
    samples_used: int
    cutoff: float = 0.0
    decimate: int = 1
    inertia_share: float = math.nan

    def relative_std(self) -> dict[str, float]:
        """Standard error / |value| per parameter (large: the record does not excite it)."""
        values = (self.mass, self.viscous, self.coulomb, self.offset)
        stds = (self.mass_std, self.viscous_std, self.coulomb_std, self.offset_std)
        return {
            n: (s / abs(v) if v != 0.0 else math.inf)
            for n, v, s in zip(PARAMETERS, values, stds, strict=True)
        }

    def model(self, velocity: ArrayLike, acceleration: ArrayLike) -> FloatArray:
        """The model's force [N] at velocity [m/s] and acceleration [m/s^2]."""
        v = np.asarray(velocity, dtype=float)
        a = np.asarray(acceleration, dtype=float)
        return np.asarray(
            self.mass * a + self.viscous * v + self.coulomb * np.sign(v) + self.offset
        )


@dataclass(frozen=True)
class FilteredRecord:
    """The record after IDIM-LS's filtering: time [s], velocity [m/s], acceleration [m/s^2]
    and force [N], all at the original rate, and the mask of the rows the fit uses."""

    time: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    force: FloatArray
    used: NDArray[np.bool_]


def _check_time(t: FloatArray, owner: str, tolerance: float) -> float:
    steps = np.diff(t)
    if not np.all(steps > 0.0):
        first = int(np.argmax(~(steps > 0.0)))
        raise IdentificationError(
            f"{owner}: time at sample {first + 1}",
            f"goes from {t[first]!r} to {t[first + 1]!r} s: expected strictly increasing time",
        )
    dt = float(np.median(steps))
    worst = int(np.argmax(np.abs(steps - dt)))
    if abs(steps[worst] - dt) > tolerance * dt:
        raise IdentificationError(
            f"{owner}: time step {steps[worst]:.6g} s at sample {worst + 1}",
            f"expected regular sampling (median step {dt:.6g} s, within {tolerance:.0%})",
        )
    return dt


def _check_clipping(force: FloatArray, owner: str, run: int) -> None:
    for name, extreme in (("maximum", force.max()), ("minimum", force.min())):
        at = np.concatenate([[0], (force == extreme).astype(np.int8), [0]])
        edges = np.diff(at)
        starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
        longest = int((stops - starts).max())
        if longest >= run:
            first = int(starts[int(np.argmax(stops - starts))])
            raise IdentificationError(
                f"{owner}: force",
                f"sits at its {name} {extreme:.6g} N for {longest} samples from sample {first}: "
                f"expected an unclipped force (fewer than {run} samples on its extreme)",
            )


def filter_record(
    t: ArrayLike,
    position: ArrayLike,
    force: ArrayLike,
    *,
    cutoff: float | None = None,
    time_tolerance: float = TIME_TOLERANCE,
    clip_run: int = CLIP_RUN,
    still_fraction: float = STILL_FRACTION,
) -> FilteredRecord:
    """Steps 1, 2 and 4 of the method (see the module docstring), with the checks of
    :func:`fit_rigid_body`; ``cutoff`` [Hz] defaults to :data:`CUTOFF_FRACTION` of the rate."""
    owner = "fit_rigid_body"
    ts = np.asarray(t, dtype=float).ravel()
    q = np.asarray(position, dtype=float).ravel()
    f = np.asarray(force, dtype=float).ravel()
    if not ts.size == q.size == f.size:
        raise IdentificationError(
            f"{owner}: time ({ts.size}), position ({q.size}) and force ({f.size})",
            "expected equal lengths",
        )
    for name, a in (("time", ts), ("position", q), ("force", f)):
        if not np.all(np.isfinite(a)):
            raise IdentificationError(f"{owner}: {name}", "expected finite numbers")
    minimum = 10 * MIN_ROWS
    if ts.size < minimum:
        raise IdentificationError(f"{owner}: {ts.size} samples", f"expected at least {minimum}")
    dt = _check_time(ts, owner, time_tolerance)
    rate = 1.0 / dt
    if not float(np.ptp(q)) > 0.0:
        raise IdentificationError(f"{owner}: position", "no motion: expected the axis to move")
    _check_clipping(f, owner, clip_run)
    fc = CUTOFF_FRACTION * rate if cutoff is None else float(cutoff)
    if not 0.0 < fc < 0.5 * rate:
        raise IdentificationError(
            f"{owner}: cutoff = {fc!r} Hz", f"expected 0 < cutoff < {0.5 * rate:g} Hz (Nyquist)"
        )
    sos = signal.butter(FILTER_ORDER, fc, fs=rate, output="sos")
    qf = signal.sosfiltfilt(sos, q)
    ff = signal.sosfiltfilt(sos, f)
    v = np.gradient(qf, dt)
    a = np.gradient(v, dt)
    guard = math.ceil(3.0 * rate / fc)  # filter start-up at both ends
    used = np.zeros(ts.size, dtype=bool)
    used[guard : ts.size - guard] = True
    speed = np.abs(v[used]) if used.any() else np.abs(v)
    threshold = still_fraction * float(np.percentile(speed, 99.0))
    used &= np.abs(v) > threshold
    # the filtered force smears the Coulomb step over the filter's response: leave out
    # 1.5 / cutoff seconds either side of every reversal too
    reversals = np.nonzero(np.sign(v[1:]) != np.sign(v[:-1]))[0]
    if reversals.size:
        near = np.zeros(ts.size + 1, dtype=np.int64)
        width = math.ceil(1.5 * rate / fc)
        np.add.at(near, np.clip(reversals - width, 0, ts.size), 1)
        np.add.at(near, np.clip(reversals + width + 1, 0, ts.size), -1)
        used &= np.cumsum(near[:-1]) == 0
    return FilteredRecord(ts, v, a, ff, used)


def fit_rigid_body(
    t: ArrayLike,
    position: ArrayLike,
    force: ArrayLike,
    *,
    cutoff: float | None = None,
    decimate: int | None = None,
    time_tolerance: float = TIME_TOLERANCE,
    clip_run: int = CLIP_RUN,
    still_fraction: float = STILL_FRACTION,
) -> RigidBodyFit:
    """Mass, viscous and Coulomb friction and force offset of a record by IDIM-LS.

    t [s] (strictly increasing, regular within ``time_tolerance``), position [m], force [N].
    cutoff [Hz]: the Butterworth (order 4, run forward and backward) low-pass on position and
    force, default :data:`CUTOFF_FRACTION` of the rate; decimate: keep every d-th row, default
    the largest d whose Nyquist frequency stays at or above 1.25 cutoff. Left out: the first
    and last 3/cutoff seconds (filter start-up) and samples slower than ``still_fraction``
    (5 %) of the 99th-percentile speed or within 1.5/cutoff seconds of a reversal (the sign term
    there is presliding, not Coulomb, and the filtered force's step is smeared).

    :raises IdentificationError: unequal lengths, non-finite values, non-increasing or
        irregular time, no motion, motion in one direction only (sign(v) is then constant and
        Coulomb friction and offset are one column: not separable), a clipped force
        (``clip_run`` samples at its extreme), too few rows left.
    """
    owner = "fit_rigid_body"
    record = filter_record(
        t,
        position,
        force,
        cutoff=cutoff,
        time_tolerance=time_tolerance,
        clip_run=clip_run,
        still_fraction=still_fraction,
    )
    rate = 1.0 / float(np.median(np.diff(record.time)))
    fc = CUTOFF_FRACTION * rate if cutoff is None else float(cutoff)
    d = max(1, int(rate / (2.5 * fc))) if decimate is None else int(decimate)
    if d < 1:
        raise IdentificationError(f"{owner}: decimate = {decimate!r}", "expected at least 1")
    rows = np.zeros(record.time.size, dtype=bool)
    rows[::d] = True
    rows &= record.used
    v, a, f = record.velocity[rows], record.acceleration[rows], record.force[rows]
    positive, negative = int(np.count_nonzero(v > 0.0)), int(np.count_nonzero(v < 0.0))
    if positive + negative < MIN_ROWS:
        raise IdentificationError(
            f"{owner}: {positive + negative} moving samples after filtering and decimation",
            f"expected at least {MIN_ROWS}: no motion, or too short a record",
        )
    fewest = max(MIN_ROWS // 2, (positive + negative) // 20)
    if min(positive, negative) < fewest:
        raise IdentificationError(
            f"{owner}: motion in one direction only ({positive} samples moving +, {negative} -)",
            f"expected at least {fewest} each way: Coulomb friction and offset are not "
            "separable otherwise",
        )
    w = np.column_stack([a, v, np.sign(v), np.ones_like(v)])
    theta, *_ = np.linalg.lstsq(w, f, rcond=None)
    r = f - w @ theta
    dof = w.shape[0] - w.shape[1]
    variance = float(r @ r) / dof
    covariance = variance * np.linalg.inv(w.T @ w)
    std = np.sqrt(np.diag(covariance))
    half = float(stats.t.ppf(0.975, dof)) * std
    ci = [(float(p - h), float(p + h)) for p, h in zip(theta, half, strict=True)]
    if ci[0][1] <= 0.0 or ci[1][1] < 0.0:  # a mass or damping no body has: not excited
        raise IdentificationError(
            f"{owner}: fitted mass {theta[0]:.4g} kg (95 % {ci[0][0]:.4g} .. {ci[0][1]:.4g}), "
            f"viscous {theta[1]:.4g} N s/m (95 % {ci[1][0]:.4g} .. {ci[1][1]:.4g})",
            "a record that excites them: accelerations and velocities over a range (a positive "
            "mass and a non-negative viscous friction are the only physical values)",
        )
    return RigidBodyFit(
        float(theta[0]),
        float(theta[1]),
        float(theta[2]),
        float(theta[3]),
        float(std[0]),
        float(std[1]),
        float(std[2]),
        float(std[3]),
        ci[0],
        ci[1],
        ci[2],
        ci[3],
        float(np.sqrt(np.mean(r**2))),
        int(w.shape[0]),
        fc,
        d,
        float(np.sqrt(np.mean((theta[0] * a) ** 2)) / np.sqrt(np.mean(f**2))),
    )


def read_record_csv(
    path: str | Path,
    *,
    time: str = "time",
    position: str = "position",
    force: str = "force",
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Time [s], position [m] and force [N] columns of a CSV file with a header row.

    Comma-separated, the columns found by name in the header (surrounding spaces ignored),
    read by numpy's loadtxt on those columns only.

    :raises IdentificationError: a missing or empty file, a missing column (the message lists
        the ones present), a value that is not a number (the message gives its line).
    """
    p = Path(path)
    try:
        return _read_columns(p, (time, position, force))
    except UnicodeDecodeError as err:
        raise IdentificationError(
            f"{p}", f"UTF-8 text, got byte 0x{err.object[err.start]:02x} at offset {err.start}"
        ) from err


def _read_columns(
    p: Path, wanted: tuple[str, str, str]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    try:
        with p.open(newline="", encoding="utf-8") as stream:
            header = next(csv.reader(stream), None)
    except OSError as err:
        raise IdentificationError(f"{p}", f"cannot be read ({err.strerror})") from err
    if not header:
        raise IdentificationError(f"{p}", "is empty: expected a header row and data rows")
    names = [h.strip() for h in header]
    columns: list[int] = []
    for name in wanted:
        if name not in names:
            raise IdentificationError(
                f"{p}: column {name!r}", f"not in the header; columns present: {', '.join(names)}"
            )
        columns.append(names.index(name))
    try:
        data = np.loadtxt(
            p, delimiter=",", skiprows=1, usecols=columns, ndmin=2, dtype=float, encoding="utf-8"
        )
    except UnicodeDecodeError:
        raise
    except ValueError as err:
        raise _bad_value(p, columns, names) from err
    if data.shape[0] == 0:
        raise IdentificationError(f"{p}", "has no data rows: expected a row per sample")
    return data[:, 0].copy(), data[:, 1].copy(), data[:, 2].copy()


def _bad_value(path: Path, columns: list[int], names: list[str]) -> IdentificationError:
    """The first line with a value that is not a number (read again, slowly, only on error)."""
    with path.open(newline="", encoding="utf-8") as stream:
        reader = csv.reader(stream)
        next(reader)
        for line, row in enumerate(reader, start=2):
            for c in columns:
                cell = row[c].strip() if c < len(row) else ""
                try:
                    float(cell)
                except ValueError:
                    return IdentificationError(
                        f"{path}:{line}: column {names[c]!r}", f"{cell!r} is not a number"
                    )
    return IdentificationError(f"{path}", "expected numbers in every data row")
