"""An :class:`~hil.analysis.result.AnalysisResult` as a few aligned lines for humans
(position errors in µm, velocity errors in mm/s, times in µs; ``n/a`` where a metric has no
value)."""

from __future__ import annotations

from typing import Final

from hil.analysis.result import (
    AnalysisResult,
    BusLoad,
    Integrity,
    Jitter,
    Realtime,
    RecorderCounts,
    ReversalErrors,
    Timing,
    TrackingErrors,
    ZeroVelocityErrors,
)

__all__ = ["format_report"]

_LABEL: Final = 20
#: Zero-velocity regions listed one by one; the rest are counted.
_REGIONS_LISTED: Final = 8


def _um(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1e6:.3f} µm"


def _mm_per_s(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1e3:.4g} mm/s"


def _us(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1e6:.1f} µs"


def _g(value: float | None, unit: str = "", fmt: str = ".4g") -> str:
    return "n/a" if value is None else f"{value:{fmt}}{' ' + unit if unit else ''}"


def _scaled(value: float | None, factor: float) -> float | None:
    return None if value is None else value * factor


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2%}"


def _n(value: int | None) -> str:
    return "n/a" if value is None else str(value)


def _integrity(integrity: Integrity) -> str:
    """The file (not the trial: see the outcome): whole, or cut short."""
    if integrity.truncated:
        return f"TRUNCATED: {integrity.problem}"
    if integrity.problem:
        return f"whole; note: {integrity.problem}"
    return "whole"


def _records(integrity: Integrity) -> str:
    return (
        f"{integrity.cycles} controller cycles, {integrity.truth_cycles} drive cycles,"
        f" {integrity.frames} frames; {_g(integrity.duration_s, 's', '.3f')}"
    )


def _position(tracking: TrackingErrors) -> str:
    peak, rms = tracking.peak_position_error_m, tracking.rms_position_error_m
    return f"peak {_um(peak)}, rms {_um(rms)}"


def _reversals(reversals: ReversalErrors) -> str:
    worst = (
        f", worst {_um(reversals.worst_error_m)} at t = {_g(reversals.worst_t_s, 's')}"
        if reversals.worst_error_m is not None
        else ""
    )
    return (
        f"{reversals.count}{worst};"
        f" velocity error peak {_mm_per_s(reversals.peak_velocity_error_m_per_s)}"
    )


def _zero_velocity(zero: ZeroVelocityErrors) -> str:
    """``3 regions ±0.1 s: P2N 4.1 µm at 1.885 s, ...`` (each region's pattern, peak error and
    start)."""
    each = [
        f"{r.pattern} {_g(_scaled(r.peak_error_m, 1e6), 'µm', '.3g')} at {_g(r.start_s, 's')}"
        for r in zero.each[:_REGIONS_LISTED]
    ]
    if zero.count > _REGIONS_LISTED:
        each.append(f"... ({zero.count - _REGIONS_LISTED} more)")
    plural = "" if zero.count == 1 else "s"
    regions = f"{zero.count} region{plural} ±{_g(zero.window_s, 's', '.3g')}"
    return f"{regions}: {', '.join(each)}" if each else regions


def _feedback(timing: Timing) -> str:
    return f"{timing.stale_feedback_cycles} stale cycles (longest run {timing.longest_stale_run})"


def _jitter(jitter: Jitter) -> str:
    return f"p50 {_us(jitter.p50_s)}, p99 {_us(jitter.p99_s)}, max {_us(jitter.max_s)}"


def _cycle_jitter(timing: Timing) -> str:
    source = timing.cycle_jitter_source or "n/a"
    return (
        f"{_jitter(timing.cycle_jitter)}"
        f" (from {source}, period {_us(timing.cycle_jitter.period_s)})"
    )


def _bus(bus: BusLoad) -> str:
    return (
        f"{_pct(bus.load_worst)} worst case, {_pct(bus.load_nominal)} nominal"
        f" of {bus.bitrate_bit_per_s} bit/s"
        f" ({_g(bus.bits_per_s_worst, 'bit/s', '.0f')} worst case, {bus.time_base} time)"
    )


def _recorder(recorder: RecorderCounts) -> str:
    return f"{_n(recorder.written)} written, {_n(recorder.dropped)} dropped"


def _preflight(realtime: Realtime) -> str:
    """``holds 2500 Hz: late wake-ups p50 .., p99 .., max .. over 1 s``, or ``skipped``."""
    verdict = realtime.preflight_verdict or "n/a"
    if realtime.preflight_rate_hz is None:
        return verdict
    return (
        f"{verdict} {_g(realtime.preflight_rate_hz, 'Hz')}: late wake-ups"
        f" {_jitter(realtime.preflight_late)} over {_g(realtime.preflight_seconds, 's')}"
    )


def _wakeups(realtime: Realtime) -> str:
    return (
        f"{_jitter(realtime.late)}; {_n(realtime.missed_deadlines)} missed deadlines"
        f" ({_pct(realtime.missed_fraction)})"
    )


def _host(realtime: Realtime) -> str:
    parts = (realtime.host_cpu, realtime.host_scheduler, realtime.host_memory, realtime.host_gc)
    return "; ".join(p for p in parts if p) or "n/a"


def _realtime_lines(realtime: Realtime) -> list[tuple[str, str]]:
    """A realtime recording's pre-flight, late wake-ups and host set-up (none without its
    record)."""
    if realtime == Realtime():
        return []
    return [
        ("pre-flight", _preflight(realtime)),
        ("late wake-ups", _wakeups(realtime)),
        ("realtime host", _host(realtime)),
    ]


def _lines(report: AnalysisResult) -> list[tuple[str, str]]:
    tracking, timing = report.tracking, report.timing
    return [
        ("file", report.file),
        ("outcome", report.outcome.text),
        ("file integrity", _integrity(report.integrity)),
        ("records", _records(report.integrity)),
        ("position error", _position(tracking)),
        ("velocity error", f"peak {_mm_per_s(tracking.peak_velocity_error_m_per_s)}"),
        (f"reversals ±{_g(report.reversals.window_s, 's', '.3g')}", _reversals(report.reversals)),
        ("zero velocity", _zero_velocity(report.zero_velocity)),
        ("deadlines", f"{timing.missed_deadlines} missed, min slack {_us(timing.min_slack_s)}"),
        ("feedback", _feedback(timing)),
        ("cycle jitter", _cycle_jitter(timing)),
        ("SYNC jitter", f"{_jitter(timing.sync_jitter)} ({timing.sync_frames} SYNC frames)"),
        ("bus load", _bus(report.bus)),
        ("recorder", _recorder(report.recorder)),
        *_realtime_lines(report.realtime),
    ]


def format_report(report: AnalysisResult) -> str:
    """A few aligned lines for humans from :func:`hil.analysis.report.analyze`'s result.

    A result read back from JSON (:meth:`AnalysisResult.from_dict`) gives the same text.
    """
    lines = _lines(report)
    if report.engine == "direct":
        # stepped in one process: no bus, and the cycle times say how fast it ran
        lines = [
            (label, text)
            for label, text in lines
            if label not in ("deadlines", "SYNC jitter", "bus load")
        ]
        lines.append(("engine", "direct (no bus: no frames, no SYNC, no deadlines)"))
    if report.mode == "lockstep":
        # lockstep is not paced by a clock: its cycle timing says how fast it ran, not jitter
        lines = [
            (label, f"{text} (lockstep: not paced)" if "jitter" in label else text)
            for label, text in lines
        ]
    return "\n".join(f"{label:<{_LABEL}}{text}" for label, text in lines)
