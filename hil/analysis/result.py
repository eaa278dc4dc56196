"""What :func:`hil.analysis.report.analyze` finds in a recording, as frozen dataclasses.

Units are in the field names (m, m/s, s, bit/s). A metric with no value (no finite sample,
no reversal, no SYNC frame, a zero time span, a record that was lost) is ``None``, never NaN,
so that :meth:`AnalysisResult.as_dict` is plain JSON. :meth:`AnalysisResult.as_dict` gives
the flat dict that ``hil analyze --json`` prints; :meth:`AnalysisResult.from_dict` reads it
back.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, cast, get_args

from hil.analysis.json_values import (
    flag,
    integer,
    number,
    objects,
    optional_integer,
    optional_number,
    optional_text,
    text,
)

__all__ = [
    "AnalysisResult",
    "BusLoad",
    "BusTimeBase",
    "Integrity",
    "Jitter",
    "JitterSource",
    "JsonValue",
    "RecorderCounts",
    "ReversalError",
    "ReversalErrors",
    "Timing",
    "TrackingErrors",
]

JsonValue = None | bool | int | float | str | list[Any] | dict[str, Any]
#: Where the cycle jitter was measured: the cycles' log times, or their slack.
JitterSource = Literal["cycle_log_time", "slack"]
#: The time the bus load is spread over: the wall clock, or the simulated time (lockstep).
BusTimeBase = Literal["wall", "simulated"]


@dataclass(frozen=True, kw_only=True)
class Integrity:
    """What the reader got out of the file.

    :param truncated: the file ends early; the figures come from its complete chunks.
    :param problem: what was wrong with the file, one line; empty if nothing.
    :param cycles: controller cycle records.
    :param truth_cycles: drive truth records.
    :param frames: CAN frame records.
    :param duration_s: first to last controller cycle's ``t``, s.
    """

    truncated: bool
    problem: str
    cycles: int
    truth_cycles: int
    frames: int
    duration_s: float | None

    def as_dict(self) -> dict[str, JsonValue]:
        """The flat keys of :meth:`AnalysisResult.as_dict`."""
        return {
            "truncated": self.truncated,
            "problem": self.problem,
            "cycles": self.cycles,
            "truth_cycles": self.truth_cycles,
            "frames": self.frames,
            "duration_s": self.duration_s,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Integrity:
        """Read back from :meth:`as_dict`'s keys."""
        return cls(
            truncated=flag(data, "truncated"),
            problem=text(data, "problem"),
            cycles=integer(data, "cycles"),
            truth_cycles=integer(data, "truth_cycles"),
            frames=integer(data, "frames"),
            duration_s=optional_number(data, "duration_s"),
        )


@dataclass(frozen=True, kw_only=True)
class TrackingErrors:
    """Errors over the whole trial, from the controller's ``error`` and ``velocity_error``.

    :param peak_position_error_m: largest |position error|, m.
    :param rms_position_error_m: RMS position error, m.
    :param peak_velocity_error_m_per_s: largest |velocity error|, m/s.
    """

    peak_position_error_m: float | None
    rms_position_error_m: float | None
    peak_velocity_error_m_per_s: float | None

    def as_dict(self) -> dict[str, JsonValue]:
        """The flat keys of :meth:`AnalysisResult.as_dict`."""
        return {
            "peak_position_error_m": self.peak_position_error_m,
            "rms_position_error_m": self.rms_position_error_m,
            "peak_velocity_error_m_per_s": self.peak_velocity_error_m_per_s,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrackingErrors:
        """Read back from :meth:`as_dict`'s keys."""
        return cls(
            peak_position_error_m=optional_number(data, "peak_position_error_m"),
            rms_position_error_m=optional_number(data, "rms_position_error_m"),
            peak_velocity_error_m_per_s=optional_number(data, "peak_velocity_error_m_per_s"),
        )


@dataclass(frozen=True, kw_only=True)
class ReversalError:
    """One reversal of the reference velocity (see :class:`hil.analysis.metrics.Reversal`).

    :param t_s: time of the reversal, s.
    :param direction: sign of the velocity after it, +1 or -1.
    :param peak_error_m: largest |position error| in its window, m.
    :param t_peak_s: time of that peak, s.
    :param peak_velocity_error_m_per_s: largest |velocity error| in its window, m/s.
    """

    t_s: float | None
    direction: int
    peak_error_m: float | None
    t_peak_s: float | None
    peak_velocity_error_m_per_s: float | None

    def as_dict(self) -> dict[str, JsonValue]:
        """One entry of the ``reversals`` list of :meth:`AnalysisResult.as_dict`."""
        return {
            "t_s": self.t_s,
            "direction": self.direction,
            "peak_error_m": self.peak_error_m,
            "t_peak_s": self.t_peak_s,
            "peak_velocity_error_m_per_s": self.peak_velocity_error_m_per_s,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ReversalError:
        """Read back from :meth:`as_dict`'s keys."""
        return cls(
            t_s=optional_number(data, "t_s"),
            direction=integer(data, "direction"),
            peak_error_m=optional_number(data, "peak_error_m"),
            t_peak_s=optional_number(data, "t_peak_s"),
            peak_velocity_error_m_per_s=optional_number(data, "peak_velocity_error_m_per_s"),
        )


@dataclass(frozen=True, kw_only=True)
class ReversalErrors:
    """Errors in the windows around the reversals of the reference velocity.

    :param window_s: half-width of the window around each reversal, s.
    :param worst_error_m: largest peak |position error| over the reversals, m.
    :param worst_t_s: time of the reversal with that peak, s.
    :param peak_velocity_error_m_per_s: largest peak |velocity error| over the reversals, m/s.
    :param each: the reversals, in time order.
    """

    window_s: float
    worst_error_m: float | None
    worst_t_s: float | None
    peak_velocity_error_m_per_s: float | None
    each: tuple[ReversalError, ...]

    @property
    def count(self) -> int:
        """Number of reversals."""
        return len(self.each)

    def as_dict(self) -> dict[str, JsonValue]:
        """The flat keys of :meth:`AnalysisResult.as_dict`."""
        return {
            "reversal_window_s": self.window_s,
            "reversal_count": self.count,
            "worst_reversal_error_m": self.worst_error_m,
            "worst_reversal_t_s": self.worst_t_s,
            "reversal_velocity_error_m_per_s": self.peak_velocity_error_m_per_s,
            "reversals": [r.as_dict() for r in self.each],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ReversalErrors:
        """Read back from :meth:`as_dict`'s keys (``reversal_count`` follows from the list)."""
        return cls(
            window_s=number(data, "reversal_window_s"),
            worst_error_m=optional_number(data, "worst_reversal_error_m"),
            worst_t_s=optional_number(data, "worst_reversal_t_s"),
            peak_velocity_error_m_per_s=optional_number(data, "reversal_velocity_error_m_per_s"),
            each=tuple(ReversalError.from_dict(r) for r in objects(data, "reversals")),
        )


@dataclass(frozen=True, kw_only=True)
class Jitter:
    """Deviations of a periodic event from its period (see
    :class:`hil.analysis.metrics.JitterStats`); every field None when it was not measured.

    :param period_s: the period the deviations are measured from, s (for slack: its median).
    :param p50_s: median |deviation|, s.
    :param p99_s: 99th percentile (nearest rank) of |deviation|, s.
    :param max_s: largest |deviation|, s.
    """

    period_s: float | None = None
    p50_s: float | None = None
    p99_s: float | None = None
    max_s: float | None = None

    def as_dict(self, prefix: str) -> dict[str, JsonValue]:
        """The flat keys ``{prefix}_period_s``, ``{prefix}_jitter_p50_s`` etc."""
        return {
            f"{prefix}_period_s": self.period_s,
            f"{prefix}_jitter_p50_s": self.p50_s,
            f"{prefix}_jitter_p99_s": self.p99_s,
            f"{prefix}_jitter_max_s": self.max_s,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], prefix: str) -> Jitter:
        """Read back from :meth:`as_dict`'s keys."""
        return cls(
            period_s=optional_number(data, f"{prefix}_period_s"),
            p50_s=optional_number(data, f"{prefix}_jitter_p50_s"),
            p99_s=optional_number(data, f"{prefix}_jitter_p99_s"),
            max_s=optional_number(data, f"{prefix}_jitter_max_s"),
        )


@dataclass(frozen=True, kw_only=True)
class Timing:
    """Deadlines, feedback arrival and jitter of the cycles and of SYNC.

    :param missed_deadlines: cycles with a negative slack.
    :param min_slack_s: smallest finite slack, s.
    :param stale_feedback_cycles: cycles whose feedback did not arrive.
    :param longest_stale_run: most such cycles in a row.
    :param cycle_jitter_source: what the cycle jitter was measured on (None: not measured).
    :param cycle_jitter: jitter of the controller cycles.
    :param sync_frames: SYNC frames counted (the tx ones when there are any).
    :param sync_jitter: jitter of the SYNC frames' log times.
    """

    missed_deadlines: int
    min_slack_s: float | None
    stale_feedback_cycles: int
    longest_stale_run: int
    cycle_jitter_source: JitterSource | None
    cycle_jitter: Jitter
    sync_frames: int
    sync_jitter: Jitter

    def as_dict(self) -> dict[str, JsonValue]:
        """The flat keys of :meth:`AnalysisResult.as_dict`."""
        return {
            "missed_deadlines": self.missed_deadlines,
            "min_slack_s": self.min_slack_s,
            "stale_feedback_cycles": self.stale_feedback_cycles,
            "longest_stale_run": self.longest_stale_run,
            "cycle_jitter_source": self.cycle_jitter_source,
            **self.cycle_jitter.as_dict("cycle"),
            "sync_frames": self.sync_frames,
            **self.sync_jitter.as_dict("sync"),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Timing:
        """Read back from :meth:`as_dict`'s keys."""
        source = optional_text(data, "cycle_jitter_source", get_args(JitterSource))
        return cls(
            missed_deadlines=integer(data, "missed_deadlines"),
            min_slack_s=optional_number(data, "min_slack_s"),
            stale_feedback_cycles=integer(data, "stale_feedback_cycles"),
            longest_stale_run=integer(data, "longest_stale_run"),
            cycle_jitter_source=cast(JitterSource | None, source),
            cycle_jitter=Jitter.from_dict(data, "cycle"),
            sync_frames=integer(data, "sync_frames"),
            sync_jitter=Jitter.from_dict(data, "sync"),
        )


@dataclass(frozen=True, kw_only=True)
class BusLoad:
    """Bits the recorded frames put on the bus (see :class:`hil.analysis.metrics.BusLoadStats`).

    :param time_base: the time the frames are spread over.
    :param bitrate_bit_per_s: bit rate, bit/s.
    :param duration_s: that time, s.
    :param bits_worst: frame lengths with worst-case bit stuffing, bits.
    :param bits_nominal: frame lengths without stuff bits, bits.
    :param bits_per_s_worst: worst-case bits per second, bit/s.
    :param bits_per_s_nominal: nominal bits per second, bit/s.
    :param load_worst: fraction of the bus time, worst-case stuffing (1.0 = saturated).
    :param load_nominal: fraction of the bus time without stuff bits.
    """

    time_base: BusTimeBase
    bitrate_bit_per_s: int
    duration_s: float
    bits_worst: int
    bits_nominal: int
    bits_per_s_worst: float | None
    bits_per_s_nominal: float | None
    load_worst: float | None
    load_nominal: float | None

    def as_dict(self) -> dict[str, JsonValue]:
        """The flat keys of :meth:`AnalysisResult.as_dict`."""
        return {
            "bus_time_base": self.time_base,
            "bus_bitrate_bit_per_s": self.bitrate_bit_per_s,
            "bus_duration_s": self.duration_s,
            "bus_bits_worst": self.bits_worst,
            "bus_bits_nominal": self.bits_nominal,
            "bus_bits_per_s_worst": self.bits_per_s_worst,
            "bus_bits_per_s_nominal": self.bits_per_s_nominal,
            "bus_load_worst": self.load_worst,
            "bus_load_nominal": self.load_nominal,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BusLoad:
        """Read back from :meth:`as_dict`'s keys."""
        return cls(
            time_base=cast(BusTimeBase, text(data, "bus_time_base", get_args(BusTimeBase))),
            bitrate_bit_per_s=integer(data, "bus_bitrate_bit_per_s"),
            duration_s=number(data, "bus_duration_s"),
            bits_worst=integer(data, "bus_bits_worst"),
            bits_nominal=integer(data, "bus_bits_nominal"),
            bits_per_s_worst=optional_number(data, "bus_bits_per_s_worst"),
            bits_per_s_nominal=optional_number(data, "bus_bits_per_s_nominal"),
            load_worst=optional_number(data, "bus_load_worst"),
            load_nominal=optional_number(data, "bus_load_nominal"),
        )


@dataclass(frozen=True, kw_only=True)
class RecorderCounts:
    """The recorder's own counts, from the metadata record it writes when it closes (each None
    when that record was lost, as in a file cut short).

    :param written: records written.
    :param dropped: records dropped (queue full).
    :param rejected: records rejected.
    """

    written: int | None
    dropped: int | None
    rejected: int | None

    def as_dict(self) -> dict[str, JsonValue]:
        """The flat keys of :meth:`AnalysisResult.as_dict`."""
        return {
            "recorder_written": self.written,
            "recorder_dropped": self.dropped,
            "recorder_rejected": self.rejected,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RecorderCounts:
        """Read back from :meth:`as_dict`'s keys."""
        return cls(
            written=optional_integer(data, "recorder_written"),
            dropped=optional_integer(data, "recorder_dropped"),
            rejected=optional_integer(data, "recorder_rejected"),
        )


@dataclass(frozen=True, kw_only=True)
class AnalysisResult:
    """The metrics of one recording.

    :param file: the recording's path.
    :param mode: the trial's pacing (``"lockstep"``, ``"realtime"``) from its metadata.
    :param rate_hz: the trial's cycle rate from its metadata, Hz.
    :param integrity: what was read and whether the file is whole.
    :param tracking: position and velocity errors over the whole trial.
    :param reversals: errors around the reversals of the reference velocity.
    :param timing: deadlines, feedback and jitter.
    :param bus: bus load.
    :param recorder: the recorder's counts.
    """

    file: str
    mode: str | None
    rate_hz: float | None
    integrity: Integrity
    tracking: TrackingErrors
    reversals: ReversalErrors
    timing: Timing
    bus: BusLoad
    recorder: RecorderCounts

    def as_dict(self) -> dict[str, JsonValue]:
        """One flat dict of plain JSON values (units in the keys, None for no value): the
        output of ``hil analyze --json``."""
        return {
            "file": self.file,
            **self.integrity.as_dict(),
            **self.tracking.as_dict(),
            **self.reversals.as_dict(),
            **self.timing.as_dict(),
            "mode": self.mode,
            "rate_hz": self.rate_hz,
            **self.bus.as_dict(),
            **self.recorder.as_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AnalysisResult:
        """Read back :meth:`as_dict` (e.g. parsed ``hil analyze --json`` output).

        :raises kernel.errors.ConfigError: a key is missing or its value has the wrong type.
        """
        return cls(
            file=text(data, "file"),
            mode=optional_text(data, "mode"),
            rate_hz=optional_number(data, "rate_hz"),
            integrity=Integrity.from_dict(data),
            tracking=TrackingErrors.from_dict(data),
            reversals=ReversalErrors.from_dict(data),
            timing=Timing.from_dict(data),
            bus=BusLoad.from_dict(data),
            recorder=RecorderCounts.from_dict(data),
        )
