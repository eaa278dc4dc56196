"""Metrics of a trial: pure functions on numpy arrays, SI units (m, m/s, s, bit/s).

NaN samples (e.g. a position error before the first feedback) are left out of peaks and RMS
values; a metric with no finite sample is NaN. Times are s unless the name says ns.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hil.bus.load import frame_bits
from kernel.errors import ConfigError
from kernel.params import check_integer, check_number

__all__ = [
    "DEFAULT_REVERSAL_WINDOW_S",
    "DEFAULT_VELOCITY_DEADBAND",
    "BusLoadStats",
    "FeedbackLoss",
    "JitterStats",
    "Reversal",
    "ZeroVelocityRegion",
    "bus_load",
    "feedback_losses",
    "missed_deadlines",
    "peak_abs",
    "percentile",
    "period_jitter",
    "reversal_errors",
    "rms",
    "slack_jitter",
    "worst_reversal",
    "worst_zero_velocity",
    "zero_velocity_regions",
]

#: Half-width of the window around a velocity reversal, s.
DEFAULT_REVERSAL_WINDOW_S: Final = 0.1
#: Reference velocities at or below this magnitude count as zero, m/s.
DEFAULT_VELOCITY_DEADBAND: Final = 1e-9
_MAX_DATA_BYTES: Final = 8

FloatArray = NDArray[np.float64]


def _floats(values: ArrayLike) -> FloatArray:
    return np.asarray(values, dtype=np.float64).reshape(-1)


def peak_abs(values: ArrayLike) -> float:
    """Largest magnitude of the finite samples (NaN if there are none), unit of ``values``."""
    x = np.abs(_floats(values))
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else float("nan")


def rms(values: ArrayLike) -> float:
    """Root mean square of the finite samples (NaN if there are none), unit of ``values``."""
    x = _floats(values)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def percentile(values: ArrayLike, q: float) -> float:
    """Nearest-rank ``q``-th percentile (0..100) of the finite samples; NaN if none.

    The value at rank ceil(q/100 n) of the sorted samples, as
    :meth:`hil.link.cyclic.CycleStats.jitter_percentile`.
    """
    x = _floats(values)
    x = x[np.isfinite(x)]
    if not x.size:
        return float("nan")
    return float(np.percentile(x, q, method="inverted_cdf"))


@dataclass(frozen=True)
class Reversal:
    """A sign change of the reference velocity and the position error around it.

    :param index: first sample with the new sign.
    :param t_s: time of the reversal, s: the zero crossing interpolated between the samples
        either side, or the middle of the samples at zero velocity between them.
    :param direction: sign of the velocity after the reversal, +1 or -1.
    :param window_start_s: start of the window searched, s (reversal - w).
    :param window_end_s: end of the window searched, s (reversal + w; a stop at zero velocity
        widens the window to cover it).
    :param peak_error_m: largest |position error| in the window, m (NaN if none finite).
    :param t_peak_s: time of that peak, s (NaN if none).
    :param peak_velocity_error_m_per_s: largest |velocity error| in the window, m/s (NaN if
        none finite or no velocity error was given).
    """

    index: int
    t_s: float
    direction: int
    window_start_s: float
    window_end_s: float
    peak_error_m: float
    t_peak_s: float
    peak_velocity_error_m_per_s: float = float("nan")


def _window_peak(values: FloatArray, lo: int, hi: int) -> tuple[int, float]:
    """Index and value of the largest finite |value| in values[lo:hi] (-1, NaN if none)."""
    window = values[lo:hi]
    finite = np.isfinite(window)
    if not finite.any():
        return -1, float("nan")
    at = lo + int(np.argmax(np.where(finite, window, -np.inf)))
    return at, float(values[at])


def reversal_errors(
    t: ArrayLike,
    ref_velocity: ArrayLike,
    error: ArrayLike,
    window_s: float = DEFAULT_REVERSAL_WINDOW_S,
    deadband: float = DEFAULT_VELOCITY_DEADBAND,
    velocity_error: ArrayLike | None = None,
) -> list[Reversal]:
    """Find the reversals of the reference velocity and the peak position error around each.

    A reversal is a change of sign between two successive samples whose |velocity| exceeds
    ``deadband``; samples at (or within ``deadband`` of) zero between them are a stop, and the
    window then spans from ``window_s`` before the stop to ``window_s`` after it.

    :param t: sample times, s, non-decreasing.
    :param ref_velocity: reference velocity, m/s.
    :param error: position error, m.
    :param window_s: half-width of the window, s, >= 0.
    :param deadband: velocity magnitude treated as zero, m/s, >= 0.
    :param velocity_error: velocity error, m/s (optional; its peak per window is reported).
    """
    check_number("reversal_errors", "window_s", window_s, "s", at_least=0.0)
    check_number("reversal_errors", "deadband", deadband, "m/s", at_least=0.0)
    times, v, e = _floats(t), _floats(ref_velocity), _floats(error)
    if not times.size == v.size == e.size:
        raise ConfigError(
            "reversal_errors", "t", f"arrays of one length, got {times.size}, {v.size}, {e.size}"
        )
    sign = np.where(v > deadband, 1, np.where(v < -deadband, -1, 0))
    moving = np.flatnonzero(sign)
    change = np.flatnonzero(sign[moving[1:]] != sign[moving[:-1]])
    magnitude = np.abs(e)
    velocity_magnitude = None
    if velocity_error is not None:
        velocity_magnitude = np.abs(_floats(velocity_error))
        if velocity_magnitude.size != times.size:
            raise ConfigError(
                "reversal_errors",
                "velocity_error",
                f"an array of {times.size} samples, got {velocity_magnitude.size}",
            )
    reversals: list[Reversal] = []
    for k in change:
        before, after = int(moving[k]), int(moving[k + 1])
        if after == before + 1:
            # Linear zero crossing between the two samples.
            v0, v1 = v[before], v[after]
            t_rev = float(times[before] + (times[after] - times[before]) * v0 / (v0 - v1))
            stop_start = stop_end = t_rev
        else:
            stop_start, stop_end = float(times[before + 1]), float(times[after - 1])
            t_rev = 0.5 * (stop_start + stop_end)
        lo = int(np.searchsorted(times, stop_start - window_s, side="left"))
        hi = int(np.searchsorted(times, stop_end + window_s, side="right"))
        at, peak = _window_peak(magnitude, lo, hi)
        t_peak = float(times[at]) if at >= 0 else float("nan")
        velocity_peak = float("nan")
        if velocity_magnitude is not None:
            velocity_peak = _window_peak(velocity_magnitude, lo, hi)[1]
        reversals.append(
            Reversal(
                index=after,
                t_s=t_rev,
                direction=int(sign[after]),
                window_start_s=stop_start - window_s,
                window_end_s=stop_end + window_s,
                peak_error_m=peak,
                t_peak_s=t_peak,
                peak_velocity_error_m_per_s=velocity_peak,
            )
        )
    return reversals


def worst_reversal(reversals: list[Reversal]) -> Reversal | None:
    """The reversal with the largest peak error (None if there is none with a finite peak)."""
    finite = [r for r in reversals if np.isfinite(r.peak_error_m)]
    return max(finite, key=lambda r: r.peak_error_m) if finite else None


@dataclass(frozen=True)
class ZeroVelocityRegion:
    """A run of cycles the controller labelled with a zero-velocity pattern (000 Fig. 7), and
    the position error around it.

    :param start: first cycle of the run (an index of the samples).
    :param end: last cycle of the run.
    :param start_s: its time, s.
    :param end_s: the last cycle's time, s.
    :param pattern: the label of the last cycle (P2N, N2P, P2P, N2N): where the motion goes
        (a stop braked from positive velocity is P2N until the acceleration turns positive).
    :param window_start_s: start of the window searched, s (start_s - w).
    :param window_end_s: end of the window searched, s (end_s + w).
    :param peak_error_m: largest |position error| in the window, m (NaN if none finite).
    :param t_peak_s: time of that peak, s (NaN if none).
    """

    start: int
    end: int
    start_s: float
    end_s: float
    pattern: str
    window_start_s: float
    window_end_s: float
    peak_error_m: float
    t_peak_s: float


def zero_velocity_regions(
    t: ArrayLike,
    pattern: ArrayLike,
    error: ArrayLike,
    window_s: float = DEFAULT_REVERSAL_WINDOW_S,
) -> list[ZeroVelocityRegion]:
    """The zero-velocity regions of a trial, from each cycle's recorded pattern, and the peak
    position error of each widened by ``window_s`` either side.

    A region is a run of successive samples with a non-empty pattern. The window is that of
    :func:`reversal_errors` (a reversal's stop widened by w): the error a reversal or a restart
    leaves peaks after the few cycles of the region (the presliding travel that follows), so
    the region alone would miss it.

    :param t: sample times, s, non-decreasing.
    :param pattern: each sample's label, "" outside a region.
    :param error: position error, m.
    :param window_s: widening either side, s, >= 0.
    """
    check_number("zero_velocity_regions", "window_s", window_s, "s", at_least=0.0)
    times, e = _floats(t), _floats(error)
    labels = np.asarray(pattern, dtype=np.str_).reshape(-1)
    if not times.size == labels.size == e.size:
        raise ConfigError(
            "zero_velocity_regions",
            "t",
            f"arrays of one length, got {times.size}, {labels.size}, {e.size}",
        )
    inside = np.concatenate(([0], (labels != "").astype(np.int8), [0]))
    edges = np.diff(inside)
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    magnitude = np.abs(e)
    regions: list[ZeroVelocityRegion] = []
    for first, last in zip(starts.tolist(), ends.tolist(), strict=True):
        start_s, end_s = float(times[first]), float(times[last])
        lo = int(np.searchsorted(times, start_s - window_s, side="left"))
        hi = int(np.searchsorted(times, end_s + window_s, side="right"))
        at, peak = _window_peak(magnitude, lo, hi)
        regions.append(
            ZeroVelocityRegion(
                start=first,
                end=last,
                start_s=start_s,
                end_s=end_s,
                pattern=str(labels[last]),
                window_start_s=start_s - window_s,
                window_end_s=end_s + window_s,
                peak_error_m=peak,
                t_peak_s=float(times[at]) if at >= 0 else float("nan"),
            )
        )
    return regions


def worst_zero_velocity(regions: list[ZeroVelocityRegion]) -> ZeroVelocityRegion | None:
    """The region with the largest peak error (None if there is none with a finite peak)."""
    finite = [r for r in regions if np.isfinite(r.peak_error_m)]
    return max(finite, key=lambda r: r.peak_error_m) if finite else None


def missed_deadlines(slack: ArrayLike) -> int:
    """Cycles whose slack is negative (NaN, as in lockstep, is not a miss)."""
    s = _floats(slack)
    return int(np.count_nonzero(s < 0.0))


@dataclass(frozen=True)
class JitterStats:
    """Timing deviations of a periodic event, s.

    :param samples: number of deviations.
    :param nominal_s: the period the deviations are measured from, s (for slack: its median).
    :param p50_s: median |deviation|, s.
    :param p99_s: 99th percentile (nearest rank) of |deviation|, s.
    :param max_s: largest |deviation|, s.
    """

    samples: int
    nominal_s: float
    p50_s: float
    p99_s: float
    max_s: float


def _deviation_stats(deviation: FloatArray, nominal_s: float) -> JitterStats | None:
    dev = np.abs(deviation[np.isfinite(deviation)])
    if not dev.size:
        return None
    return JitterStats(
        samples=int(dev.size),
        nominal_s=nominal_s,
        p50_s=percentile(dev, 50.0),
        p99_s=percentile(dev, 99.0),
        max_s=float(dev.max()),
    )


def period_jitter(times_ns: ArrayLike, nominal_period_s: float | None = None) -> JitterStats | None:
    """Jitter of the intervals between successive events: |dt - nominal|, s.

    :param times_ns: event times, integer ns, in order (e.g. SYNC frame or cycle log times).
    :param nominal_period_s: the intended period, s; by default the median interval.
    :returns: None with fewer than two events.
    """
    stamps = np.asarray(times_ns, dtype=np.int64).reshape(-1)
    if stamps.size < 2:
        return None
    dt = np.diff(stamps).astype(np.float64) * 1e-9
    nominal = float(np.median(dt)) if nominal_period_s is None else float(nominal_period_s)
    return _deviation_stats(dt - nominal, nominal)


def slack_jitter(slack: ArrayLike) -> JitterStats | None:
    """Jitter seen in the slack to the deadline: |slack - median slack|, s.

    :returns: None when no slack is finite (lockstep).
    """
    s = _floats(slack)
    s = s[np.isfinite(s)]
    if not s.size:
        return None
    median = float(np.median(s))
    return _deviation_stats(s - median, median)


@dataclass(frozen=True)
class FeedbackLoss:
    """Cycles without fresh feedback.

    :param stale_cycles: cycles whose feedback did not arrive.
    :param longest_run: most such cycles in a row.
    """

    stale_cycles: int
    longest_run: int


def feedback_losses(fresh: ArrayLike) -> FeedbackLoss:
    """Count the cycles whose feedback was not fresh, and the longest run of them."""
    stale = ~np.asarray(fresh, dtype=np.bool_).reshape(-1)
    if not stale.any():
        return FeedbackLoss(0, 0)
    edges = np.diff(np.concatenate(([0], stale.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return FeedbackLoss(int(stale.sum()), int((ends - starts).max()))


@dataclass(frozen=True)
class BusLoadStats:
    """Bits the recorded frames put on the bus.

    :param frames: frames counted.
    :param duration_s: time they are spread over, s.
    :param bits_worst: sum of the frame lengths with worst-case bit stuffing, bits.
    :param bits_nominal: the same without stuff bits, bits.
    :param bitrate: bit rate, bit/s.
    """

    frames: int
    duration_s: float
    bits_worst: int
    bits_nominal: int
    bitrate: int

    @property
    def bits_per_s_worst(self) -> float:
        """Worst-case bits per second, bit/s (NaN for a zero duration)."""
        return self.bits_worst / self.duration_s if self.duration_s > 0 else float("nan")

    @property
    def bits_per_s_nominal(self) -> float:
        """Nominal bits per second, bit/s (NaN for a zero duration)."""
        return self.bits_nominal / self.duration_s if self.duration_s > 0 else float("nan")

    @property
    def load_worst(self) -> float:
        """Fraction of the bus time, worst-case stuffing (1.0 = saturated)."""
        return self.bits_per_s_worst / self.bitrate

    @property
    def load_nominal(self) -> float:
        """Fraction of the bus time without stuff bits."""
        return self.bits_per_s_nominal / self.bitrate


def _bits_table(worst_case_stuffing: bool) -> NDArray[np.int64]:
    """Frame length [bits] indexed by [extended, data bytes]."""
    return np.array(
        [
            [frame_bits(n, extended, worst_case_stuffing) for n in range(_MAX_DATA_BYTES + 1)]
            for extended in (False, True)
        ],
        dtype=np.int64,
    )


def bus_load(
    dlc: ArrayLike,
    extended: ArrayLike,
    remote: ArrayLike,
    duration_s: float,
    bitrate: int,
) -> BusLoadStats:
    """Bus load of a list of CAN 2.0 frames, from :func:`hil.bus.load.frame_bits`.

    A remote frame carries no data bytes; a DLC above 8 means 8 bytes (CAN 2.0).

    :param dlc: data length code of each frame.
    :param extended: 29-bit identifier, per frame.
    :param remote: remote frame, per frame.
    :param duration_s: time the frames were sent in, s, >= 0.
    :param bitrate: bit rate, bit/s, > 0.
    """
    check_integer("bus_load", "bitrate", bitrate, "bit/s", at_least=1, strict=True)
    check_number("bus_load", "duration_s", duration_s, "s", at_least=0.0)
    codes = np.asarray(dlc, dtype=np.int64).reshape(-1)
    ext = np.asarray(extended, dtype=np.bool_).reshape(-1)
    rtr = np.asarray(remote, dtype=np.bool_).reshape(-1)
    if not codes.size == ext.size == rtr.size:
        raise ConfigError(
            "bus_load", "dlc", f"arrays of one length, got {codes.size}, {ext.size}, {rtr.size}"
        )
    if codes.size and codes.min() < 0:
        raise ConfigError("bus_load", "dlc", f"data length codes >= 0, got {int(codes.min())}")
    data_bytes = np.where(rtr, 0, np.minimum(codes, _MAX_DATA_BYTES))
    row = ext.astype(np.int64)
    return BusLoadStats(
        frames=int(codes.size),
        duration_s=float(duration_s),
        bits_worst=int(_bits_table(True)[row, data_bytes].sum()),
        bits_nominal=int(_bits_table(False)[row, data_bytes].sum()),
        bitrate=bitrate,
    )
