"""Analyse a recording: the metrics of :mod:`hil.analysis.metrics` as one
:class:`~hil.analysis.result.AnalysisResult` (SI units; None where a metric has no value), and
a short text for humans (:func:`~hil.analysis.text.format_report`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, Final, get_args

import numpy as np
from numpy.typing import NDArray

from hil.analysis.contour import axis_tables
from hil.analysis.metrics import (
    DEFAULT_REVERSAL_WINDOW_S,
    DEFAULT_VELOCITY_DEADBAND,
    JitterStats,
    bus_load,
    feedback_losses,
    missed_deadlines,
    peak_abs,
    period_jitter,
    reversal_errors,
    rms,
    slack_jitter,
    worst_reversal,
    worst_zero_velocity,
    zero_velocity_regions,
)
from hil.analysis.result import (
    AnalysisResult,
    BusLoad,
    BusTimeBase,
    Integrity,
    Jitter,
    JitterSource,
    Outcome,
    OutcomeLabel,
    PatternLabel,
    Realtime,
    RecorderCounts,
    ReversalError,
    ReversalErrors,
    Timing,
    TrackingErrors,
    ZeroVelocityError,
    ZeroVelocityErrors,
)
from hil.analysis.text import format_report  # here too: callers import both from report
from hil.recording.reader import LOG_TIME, NO_CYCLE, Recording, Table
from hil.recording.run_summary import REALTIME_METADATA, recorded_outcome
from hil.recording.writer import RECORDER_METADATA

__all__ = ["SYNC_ID", "AnalysisResult", "analyze", "analyze_axes", "format_report"]

#: CANopen SYNC identifier (COB-ID 0x080), whose frames give the SYNC jitter.
SYNC_ID: Final = 0x080
#: The recorded pattern labels, as the result's type.
_LABELS: Final[dict[str, PatternLabel]] = {label: label for label in get_args(PatternLabel)}
#: The outcomes' names, as the result's type.
_KINDS: Final[dict[str, OutcomeLabel]] = {label: label for label in get_args(OutcomeLabel)}


def _num(value: float | np.floating[Any]) -> float | None:
    x = float(value)
    return x if math.isfinite(x) else None


def _rate(trial: Mapping[str, str]) -> float | None:
    try:
        rate = float(trial["rate_hz"])
    except (KeyError, ValueError):
        return None
    return rate if math.isfinite(rate) and rate > 0 else None


def _count(metadata: Mapping[str, str] | None, key: str) -> int | None:
    if metadata is None:
        return None
    try:
        return int(metadata[key])
    except (KeyError, ValueError):
        return None


def _outcome(recording: Recording) -> Outcome:
    ended = recorded_outcome(recording.metadata)
    return Outcome(
        kind=_KINDS[ended.kind.value],
        text=ended.describe(),
        reason=ended.reason,
        stopped_by=ended.stopped_by or None,
        planned_cycles=ended.planned_cycles,
        emcy_code=ended.emcy_code,
        emcy_meaning=ended.emcy_meaning or None,
    )


def _integrity(recording: Recording) -> Integrity:
    t = recording.cycles["t"]
    return Integrity(
        truncated=recording.truncated,
        problem=recording.problem,
        cycles=len(recording.cycles),
        truth_cycles=len(recording.truth),
        frames=len(recording.frames),
        duration_s=_num(t[-1] - t[0]) if len(t) else None,
    )


def _tracking(cycles: Table) -> TrackingErrors:
    return TrackingErrors(
        peak_position_error_m=_num(peak_abs(cycles["error"])),
        rms_position_error_m=_num(rms(cycles["error"])),
        peak_velocity_error_m_per_s=_num(peak_abs(cycles["velocity_error"])),
    )


def _reversals(cycles: Table, window_s: float, deadband: float) -> ReversalErrors:
    reversals = reversal_errors(
        cycles["t"], cycles["ref_velocity"], cycles["error"], window_s, deadband,
        velocity_error=cycles["velocity_error"],
    )  # fmt: skip
    velocity = [r.peak_velocity_error_m_per_s for r in reversals]
    velocity = [v for v in velocity if np.isfinite(v)]
    worst = worst_reversal(reversals)
    each = tuple(
        ReversalError(
            t_s=_num(r.t_s),
            direction=r.direction,
            peak_error_m=_num(r.peak_error_m),
            t_peak_s=_num(r.t_peak_s),
            peak_velocity_error_m_per_s=_num(r.peak_velocity_error_m_per_s),
        )
        for r in reversals
    )
    return ReversalErrors(
        window_s=float(window_s),
        count=len(each),
        worst_error_m=None if worst is None else _num(worst.peak_error_m),
        worst_t_s=None if worst is None else _num(worst.t_s),
        peak_velocity_error_m_per_s=_num(max(velocity)) if velocity else None,
        each=each,
    )


def _zero_velocity(cycles: Table, window_s: float) -> ZeroVelocityErrors:
    """The regions of the recorded ``pattern`` (an older recording's is all "": none)."""
    regions = zero_velocity_regions(cycles["t"], cycles["pattern"], cycles["error"], window_s)
    worst = worst_zero_velocity(regions)
    each = tuple(
        ZeroVelocityError(
            start_s=_num(r.start_s),
            end_s=_num(r.end_s),
            pattern=_LABELS[r.pattern],
            peak_error_m=_num(r.peak_error_m),
            t_peak_s=_num(r.t_peak_s),
        )
        for r in regions
    )
    return ZeroVelocityErrors(
        window_s=float(window_s),
        count=len(each),
        worst_error_m=None if worst is None else _num(worst.peak_error_m),
        worst_pattern=None if worst is None else _LABELS[worst.pattern],
        each=each,
    )


def _jitter(stats: JitterStats | None) -> Jitter:
    if stats is None:
        return Jitter()
    return Jitter(
        period_s=_num(stats.nominal_s),
        p50_s=_num(stats.p50_s),
        p99_s=_num(stats.p99_s),
        max_s=_num(stats.max_s),
    )


def _cycle_jitter(
    cycles: Table, nominal_period_s: float | None
) -> tuple[JitterSource | None, Jitter]:
    """From the log times, or from the slack with fewer than two cycles."""
    stats = period_jitter(cycles[LOG_TIME], nominal_period_s)
    if stats is not None:
        return "cycle_log_time", _jitter(stats)
    stats = slack_jitter(cycles["slack"])
    return ("slack" if stats is not None else None), _jitter(stats)


def _sync_times(frames: Table) -> NDArray[Any]:
    """Log times of the SYNC frames, ns: the tx ones when there are any."""
    sync = (frames["id"] == SYNC_ID) & ~frames["extended"] & ~frames["remote"]
    if (sync & (frames["direction"] == "tx")).any():
        sync &= frames["direction"] == "tx"
    times: NDArray[Any] = frames[LOG_TIME][sync]
    return times


def _timing(recording: Recording, nominal_period_s: float | None) -> Timing:
    slack = recording.cycles["slack"]
    finite_slack = slack[np.isfinite(slack)]
    losses = feedback_losses(recording.cycles["fresh"])
    source, cycle_jitter = _cycle_jitter(recording.cycles, nominal_period_s)
    sync_times = _sync_times(recording.frames)
    return Timing(
        missed_deadlines=missed_deadlines(slack),
        min_slack_s=_num(finite_slack.min()) if finite_slack.size else None,
        stale_feedback_cycles=losses.stale_cycles,
        longest_stale_run=losses.longest_run,
        cycle_jitter_source=source,
        cycle_jitter=cycle_jitter,
        sync_frames=int(sync_times.size),
        sync_jitter=_jitter(period_jitter(sync_times, nominal_period_s)),
    )


def _bus(recording: Recording, bitrate: int, nominal_period_s: float | None) -> BusLoad:
    """Over the wall time of the frames, or for lockstep over the simulated time."""
    cycles, frames = recording.cycles, recording.frames
    lockstep = recording.metadata.get("trial", {}).get("mode") == "lockstep"
    if lockstep and nominal_period_s is not None and len(cycles):
        # lockstep runs faster than the wall clock: the load that matters is that of the
        # cycles' frames at the nominal rate, over the simulated time
        in_cycles = frames["cycle"] != NO_CYCLE
        base: BusTimeBase = "simulated"
        span_s = len(cycles) * nominal_period_s
        load = bus_load(
            frames["dlc"][in_cycles],
            frames["extended"][in_cycles],
            frames["remote"][in_cycles],
            span_s,
            bitrate,
        )
    else:
        frame_times = frames[LOG_TIME]
        base = "wall"
        span_s = float(frame_times.max() - frame_times.min()) * 1e-9 if len(frames) else 0.0
        load = bus_load(frames["dlc"], frames["extended"], frames["remote"], span_s, bitrate)
    return BusLoad(
        time_base=base,
        bitrate_bit_per_s=bitrate,
        duration_s=load.duration_s,
        bits_worst=load.bits_worst,
        bits_nominal=load.bits_nominal,
        bits_per_s_worst=_num(load.bits_per_s_worst),
        bits_per_s_nominal=_num(load.bits_per_s_nominal),
        load_worst=_num(load.load_worst),
        load_nominal=_num(load.load_nominal),
    )


def _recorder(recording: Recording) -> RecorderCounts:
    counts = recording.metadata.get(RECORDER_METADATA)
    return RecorderCounts(
        written=_count(counts, "written"),
        dropped=_count(counts, "dropped"),
        rejected=_count(counts, "rejected"),
    )


def _number(metadata: Mapping[str, str], key: str) -> float | None:
    try:
        return _num(float(metadata[key]))
    except (KeyError, ValueError):
        return None


def _late(metadata: Mapping[str, str], prefix: str, period_s: float | None) -> Jitter:
    """Late wake-ups (``{prefix}_p50_s`` ...) as a jitter against ``period_s``."""
    return Jitter(
        period_s=period_s,
        p50_s=_number(metadata, f"{prefix}_p50_s"),
        p99_s=_number(metadata, f"{prefix}_p99_s"),
        max_s=_number(metadata, f"{prefix}_max_s"),
    )


def _realtime(recording: Recording, nominal_period_s: float | None) -> Realtime:
    """The ``"realtime"`` record (none: every field None)."""
    record = recording.metadata.get(REALTIME_METADATA)
    if record is None:
        return Realtime()
    rate = _number(record, "preflight_rate_hz")
    return Realtime(
        preflight_verdict=record.get("preflight_verdict"),
        preflight_rate_hz=rate,
        preflight_seconds=_number(record, "preflight_seconds"),
        preflight_late=_late(record, "preflight_late", 1.0 / rate if rate else None),
        late=_late(record, "late", nominal_period_s),
        missed_deadlines=_count(record, "missed_deadlines"),
        missed_fraction=_number(record, "missed_fraction"),
        host_cpu=record.get("host_cpu"),
        host_scheduler=record.get("host_scheduler"),
        host_memory=record.get("host_memory"),
        host_gc=record.get("host_gc"),
    )


def analyze_axes(recording: Recording, bitrate: int = 1_000_000) -> dict[int, AnalysisResult]:
    """The metrics of each axis of a recording (by node id, in order): :func:`analyze` of the
    recording with only that axis' controller cycles."""
    return {
        node: analyze(replace(recording, cycles=cycles), bitrate)
        for node, cycles in axis_tables(recording.cycles).items()
    }


def analyze(
    recording: Recording,
    bitrate: int = 1_000_000,
    *,
    reversal_window_s: float = DEFAULT_REVERSAL_WINDOW_S,
    velocity_deadband: float = DEFAULT_VELOCITY_DEADBAND,
    nominal_period_s: float | None = None,
    zero_velocity_window_s: float = DEFAULT_REVERSAL_WINDOW_S,
) -> AnalysisResult:
    """The metrics of a recording.

    :param recording: from :func:`hil.recording.reader.read_recording`.
    :param bitrate: CAN bit rate for the bus-load fraction, bit/s.
    :param reversal_window_s: half-width of the window around each reference reversal, s.
    :param velocity_deadband: reference speeds up to this count as zero, m/s.
    :param nominal_period_s: cycle (SYNC) period for the jitter, s; by default one over the
        trial's ``rate_hz``, else the median interval of the recorded times.
    :param zero_velocity_window_s: widening of each zero-velocity region either side, s (by
        default the reversals' half-width).

    Position errors come from the controller's ``error`` column, reversals from its
    ``ref_velocity`` over its ``t``, zero-velocity regions from its ``pattern`` (runs of
    labelled cycles; the label of a run's last cycle is its pattern). Cycle jitter is taken
    from the controller cycles' log times (|dt - period|), or from the slack (|slack -
    median|) when there are fewer than two cycles; SYNC jitter from the log times of the SYNC
    frames (id 0x080; the tx ones when there are any). Bus load counts every recorded frame
    over the span of the frames' log times (first to last frame); for a lockstep trial, the
    frames of the cycles over the simulated time (cycles times the period). A recording with
    several axes (a ``node_id`` column: one record per axis and cycle) gives its first axis'
    figures here (the lowest node id; its cycles count the cycles, their slack and times the
    timing, the simulated time of the bus load); :func:`analyze_axes` gives each axis'.
    """
    trial = recording.metadata.get("trial", {})
    rate = _rate(trial)
    if nominal_period_s is None and rate is not None:
        nominal_period_s = 1.0 / rate
    cycles = next(iter(axis_tables(recording.cycles).values()))  # a multi-axis one's first
    if len(cycles) != len(recording.cycles):  # each cycle once, not once per axis
        recording = replace(recording, cycles=cycles)
    return AnalysisResult(
        file=str(recording.path),
        mode=trial.get("mode"),
        engine=trial.get("engine"),
        rate_hz=rate,
        outcome=_outcome(recording),
        integrity=_integrity(recording),
        tracking=_tracking(cycles),
        reversals=_reversals(cycles, reversal_window_s, velocity_deadband),
        zero_velocity=_zero_velocity(cycles, zero_velocity_window_s),
        timing=_timing(recording, nominal_period_s),
        bus=_bus(recording, bitrate, nominal_period_s),
        recorder=_recorder(recording),
        realtime=_realtime(recording, nominal_period_s),
    )
