"""What :func:`hil.analysis.report.analyze` finds in a recording, as frozen dataclasses.

Units are in the field names (m, m/s, s, bit/s). A metric with no value (no finite sample,
no reversal, no SYNC frame, a zero time span, a record that was lost) is ``None``, never NaN,
so that :meth:`AnalysisResult.as_dict` is plain JSON. :meth:`AnalysisResult.as_dict` gives
the flat dict that ``hil analyze --json`` prints; :meth:`AnalysisResult.from_dict` reads it
back. Both follow from the fields (:mod:`hil.analysis.flat`): a field is its key, unless it
names another.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from hil.analysis.flat import JsonValue, from_flat, key, nested, to_flat

__all__ = [
    "AnalysisResult",
    "BusLoad",
    "BusTimeBase",
    "Integrity",
    "Jitter",
    "JitterSource",
    "JsonValue",
    "Outcome",
    "OutcomeLabel",
    "PatternLabel",
    "Realtime",
    "RecorderCounts",
    "ReversalError",
    "ReversalErrors",
    "Timing",
    "TrackingErrors",
    "ZeroVelocityError",
    "ZeroVelocityErrors",
]

#: Where the cycle jitter was measured: the cycles' log times, or their slack.
JitterSource = Literal["cycle_log_time", "slack"]
#: The time the bus load is spread over: the wall clock, or the simulated time (lockstep).
BusTimeBase = Literal["wall", "simulated"]
#: How a trial ended (:class:`hil.recording.run_summary.OutcomeKind`'s values).
OutcomeLabel = Literal["completed", "stopped", "aborted", "fault", "unfinished"]
#: 000's zero-velocity patterns (:class:`hil.reference.patterns.VelocityPattern`'s names).
PatternLabel = Literal["P2N", "N2P", "P2P", "N2N"]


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


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """How the trial ended, from the recording's ``"run"`` record
    (:func:`hil.recording.run_summary.recorded_outcome`): only ``completed`` is a whole trial.

    :param kind: completed, stopped (by the operator), aborted, fault (of a drive), unfinished
        (no run record: the controller was killed or the file cut short).
    :param text: the outcome in words, one line (what ``hil analyze`` prints).
    :param reason: why it ended so, one line; empty for a clean completion or stop.
    :param stopped_by: the signal that stopped it (``SIGINT``, ``SIGTERM``), else None.
    :param planned_cycles: the cycles the trial was to run (None: no run record).
    :param emcy_code: the EMCY error code of the drive fault, None if none.
    :param emcy_meaning: what that code means, None if none.
    """

    kind: OutcomeLabel = key("outcome")
    text: str = key("outcome_text")
    reason: str = key("outcome_reason")
    stopped_by: str | None = key("stopped_by")
    planned_cycles: int | None = key("planned_cycles")
    emcy_code: int | None = key("fault_emcy_code")
    emcy_meaning: str | None = key("fault_emcy_meaning")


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


@dataclass(frozen=True, kw_only=True)
class ReversalErrors:
    """Errors in the windows around the reversals of the reference velocity.

    :param window_s: half-width of the window around each reversal, s.
    :param count: number of reversals (of ``each``).
    :param worst_error_m: largest peak |position error| over the reversals, m.
    :param worst_t_s: time of the reversal with that peak, s.
    :param peak_velocity_error_m_per_s: largest peak |velocity error| over the reversals, m/s.
    :param each: the reversals, in time order.
    """

    window_s: float = key("reversal_window_s")
    count: int = key("reversal_count")
    worst_error_m: float | None = key("worst_reversal_error_m")
    worst_t_s: float | None = key("worst_reversal_t_s")
    peak_velocity_error_m_per_s: float | None = key("reversal_velocity_error_m_per_s")
    each: tuple[ReversalError, ...] = key("reversals")

    def __post_init__(self) -> None:
        if self.count != len(self.each):
            raise ValueError(f"{self.count} reversals counted, {len(self.each)} given")


@dataclass(frozen=True, kw_only=True)
class ZeroVelocityError:
    """One zero-velocity region (see :class:`hil.analysis.metrics.ZeroVelocityRegion`).

    :param start_s: time of its first cycle, s.
    :param end_s: time of its last cycle, s.
    :param pattern: the label of its last cycle: where the motion goes.
    :param peak_error_m: largest |position error| in the region widened by the window, m.
    :param t_peak_s: time of that peak, s.
    """

    start_s: float | None
    end_s: float | None
    pattern: PatternLabel
    peak_error_m: float | None
    t_peak_s: float | None


@dataclass(frozen=True, kw_only=True)
class ZeroVelocityErrors:
    """Errors in the zero-velocity regions of the reference, from each cycle's recorded
    pattern (none for a recording made before cycles had one).

    :param window_s: widening of each region either side, s.
    :param count: number of regions (of ``each``).
    :param worst_error_m: largest peak |position error| over the regions, m.
    :param worst_pattern: the pattern of the region with that peak.
    :param each: the regions, in time order.
    """

    window_s: float = key("zero_velocity_window_s")
    count: int = key("zero_velocity_count")
    worst_error_m: float | None = key("worst_zero_velocity_error_m")
    worst_pattern: PatternLabel | None = key("worst_zero_velocity_pattern")
    each: tuple[ZeroVelocityError, ...] = key("zero_velocity_regions")

    def __post_init__(self) -> None:
        if self.count != len(self.each):
            raise ValueError(f"{self.count} zero-velocity regions counted, {len(self.each)} given")


@dataclass(frozen=True, kw_only=True)
class Jitter:
    """Deviations of a periodic event from its period (see
    :class:`hil.analysis.metrics.JitterStats`); every field None when it was not measured.

    :param period_s: the period the deviations are measured from, s (for slack: its median).
    :param p50_s: median |deviation|, s.
    :param p99_s: 99th percentile (nearest rank) of |deviation|, s.
    :param max_s: largest |deviation|, s.
    """

    period_s: float | None = key("{prefix}_period_s", default=None)
    p50_s: float | None = key("{prefix}_jitter_p50_s", default=None)
    p99_s: float | None = key("{prefix}_jitter_p99_s", default=None)
    max_s: float | None = key("{prefix}_jitter_max_s", default=None)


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
    cycle_jitter: Jitter = nested("cycle")
    sync_frames: int
    sync_jitter: Jitter = nested("sync")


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

    time_base: BusTimeBase = key("bus_time_base")
    bitrate_bit_per_s: int = key("bus_bitrate_bit_per_s")
    duration_s: float = key("bus_duration_s")
    bits_worst: int = key("bus_bits_worst")
    bits_nominal: int = key("bus_bits_nominal")
    bits_per_s_worst: float | None = key("bus_bits_per_s_worst")
    bits_per_s_nominal: float | None = key("bus_bits_per_s_nominal")
    load_worst: float | None = key("bus_load_worst")
    load_nominal: float | None = key("bus_load_nominal")


@dataclass(frozen=True, kw_only=True)
class RecorderCounts:
    """The recorder's own counts, from the metadata record it writes when it closes (each None
    when that record was lost, as in a file cut short).

    :param written: records written.
    :param dropped: records dropped (queue full).
    :param rejected: records rejected.
    """

    written: int | None = key("recorder_written")
    dropped: int | None = key("recorder_dropped")
    rejected: int | None = key("recorder_rejected")


@dataclass(frozen=True, kw_only=True)
class Realtime:
    """A realtime trial's ``"realtime"`` metadata record (see
    :mod:`hil.recording.run_summary`); every field None for a lockstep trial or an older
    recording.

    :param preflight_verdict: ``"holds"``, or ``"skipped"`` (an expert's
        ``--skip-realtime-preflight``); a refused trial has no recording.
    :param preflight_rate_hz: the rate the pre-flight measured, Hz.
    :param preflight_seconds: how long it measured, s.
    :param preflight_late: its late wake-ups (period: None).
    :param late: the trial's late wake-ups: SYNC time minus its deadline (period: None).
    :param missed_deadlines: cycles that ended after the next deadline.
    :param missed_fraction: those over the cycles run.
    :param host_cpu: the loop thread's CPU affinity, as granted or refused.
    :param host_scheduler: its scheduling (``SCHED_FIFO`` granted, refused or not asked).
    :param host_memory: whether the process' memory was locked.
    :param host_gc: what was done with the garbage collector.
    """

    preflight_verdict: str | None = key("realtime_preflight", default=None)
    preflight_rate_hz: float | None = key("realtime_preflight_rate_hz", default=None)
    preflight_seconds: float | None = key("realtime_preflight_s", default=None)
    preflight_late: Jitter = nested("realtime_preflight", default=Jitter())
    late: Jitter = nested("realtime_wakeup", default=Jitter())
    missed_deadlines: int | None = key("realtime_missed_deadlines", default=None)
    missed_fraction: float | None = key("realtime_missed_fraction", default=None)
    host_cpu: str | None = key("realtime_host_cpu", default=None)
    host_scheduler: str | None = key("realtime_host_scheduler", default=None)
    host_memory: str | None = key("realtime_host_memory", default=None)
    host_gc: str | None = key("realtime_host_gc", default=None)


@dataclass(frozen=True, kw_only=True)
class AnalysisResult:
    """The metrics of one recording.

    :param file: the recording's path.
    :param mode: the trial's pacing (``"lockstep"``, ``"realtime"``) from its metadata.
    :param engine: what ran it (``"bus"``, ``"direct"``: no bus, no frames), None for a
        recording older than the direct engine (a bus one).
    :param rate_hz: the trial's cycle rate from its metadata, Hz.
    :param outcome: how the trial ended.
    :param integrity: what was read and whether the file is whole.
    :param tracking: position and velocity errors over the whole trial.
    :param reversals: errors around the reversals of the reference velocity.
    :param zero_velocity: errors in the zero-velocity regions, with their patterns.
    :param timing: deadlines, feedback and jitter.
    :param bus: bus load.
    :param recorder: the recorder's counts.
    :param realtime: a realtime trial's pre-flight, host set-up and deadline statistics.
    """

    file: str
    outcome: Outcome = nested()
    integrity: Integrity = nested()
    tracking: TrackingErrors = nested()
    reversals: ReversalErrors = nested()
    zero_velocity: ZeroVelocityErrors = nested()
    timing: Timing = nested()
    mode: str | None
    engine: str | None
    rate_hz: float | None
    bus: BusLoad = nested()
    recorder: RecorderCounts = nested()
    realtime: Realtime = nested(default=Realtime())

    def as_dict(self) -> dict[str, JsonValue]:
        """One flat dict of plain JSON values (units in the keys, None for no value): the
        output of ``hil analyze --json``."""
        return to_flat(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AnalysisResult:
        """Read back :meth:`as_dict` (e.g. parsed ``hil analyze --json`` output).

        :raises kernel.errors.ConfigError: a key is missing or its value has the wrong type.
        """
        return from_flat(cls, data)
