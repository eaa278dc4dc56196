"""analyze() on a recorded synthetic trial equals the metrics computed directly from the
records that went in; format_report() prints them for humans."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from hil.analysis import AnalysisResult, analyze, format_report
from hil.analysis.metrics import period_jitter, reversal_errors
from hil.bus.load import frame_bits
from hil.cli.analyze_cmd import analyze_command
from hil.recording import (
    CYCLE_TOPIC,
    FRAMES_TOPIC,
    TRUTH_TOPIC,
    CanFrame,
    ControllerCycle,
    Direction,
    DriveTruth,
    Recorder,
    read_recording,
)
from hil.reference.patterns import PatternClassifier
from kernel.errors import ConfigError

N = 2000
PERIOD_NS = 1_000_000
START_NS = 1_750_000_000_000_000_000


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """A 2 s trial at 1 kHz: 2 Hz cosine reference velocity (8 reversals, each a zero-velocity
    region labelled by the classifier), a known error, jittered cycle and SYNC times, some late
    cycles and lost feedback; and the raw inputs."""
    rng = np.random.default_rng(7)
    path = tmp_path_factory.mktemp("analysis") / "trial.mcap"
    t = np.arange(N) * 1e-3
    ref_velocity = 0.05 * np.cos(2 * np.pi * 2.0 * t)
    ref_acceleration = -0.05 * 2 * np.pi * 2.0 * np.sin(2 * np.pi * 2.0 * t)
    classifier = PatternClassifier(2e-3)  # 0.63 mm/s a cycle at the crossings
    labels = [classifier.update(v, a) for v, a in zip(ref_velocity, ref_acceleration, strict=True)]
    pattern = ["" if p is None else p.name for p in labels]
    error = 2e-6 * np.sin(2 * np.pi * 5.0 * t)
    error[130] = 9e-6  # 5 ms after the reversal at 0.125 s
    error[1360] = -12e-6  # 15 ms before the reversal at 1.375 s
    error[0] = math.nan  # no feedback yet in the first cycle
    velocity_error = 1e-4 * np.cos(2 * np.pi * 3.0 * t)
    slack = rng.uniform(2e-4, 6e-4, N)
    slack[[100, 900, 901]] = [-1e-5, -3e-4, -2e-5]
    fresh = np.ones(N, dtype=bool)
    fresh[[0, 500, 501, 502, 1700]] = False
    cycle_times = START_NS + np.arange(N) * PERIOD_NS + rng.integers(0, 20_000, N)
    sync_times = START_NS - 50_000 + np.arange(N) * PERIOD_NS + rng.integers(0, 5_000, N)
    frames: list[tuple[int, CanFrame]] = []
    with Recorder(path, metadata={"trial": {"name": "synthetic"}}) as rec:
        for k in range(N):
            cycle_frames = [
                (int(sync_times[k]), CanFrame(id=0x80, dlc=0, direction=Direction.TX, cycle=k)),
                (
                    int(sync_times[k]) + 60_000,
                    CanFrame(id=0x181, dlc=8, data=bytes(8), direction=Direction.RX, cycle=k),
                ),
                (
                    int(sync_times[k]) + 300_000,
                    CanFrame(id=0x201, dlc=4, data=bytes(4), direction=Direction.TX, cycle=k),
                ),
            ]
            if k % 100 == 0:
                cycle_frames.append(
                    (
                        int(sync_times[k]) + 400_000,
                        CanFrame(
                            id=0x12345, extended=True, dlc=3, data=b"abc", direction=Direction.TX
                        ),
                    )
                )
            for log_time, frame in cycle_frames:
                assert rec.record(FRAMES_TOPIC, log_time, frame)
                frames.append((log_time, frame))
            assert rec.record(
                CYCLE_TOPIC,
                int(cycle_times[k]),
                ControllerCycle(
                    cycle=k,
                    t=float(t[k]),
                    ref_position=0.0,
                    ref_velocity=float(ref_velocity[k]),
                    ref_acceleration=float(ref_acceleration[k]),
                    pattern=pattern[k],
                    position=0.0,
                    velocity=0.0,
                    error=float(error[k]),
                    velocity_error=float(velocity_error[k]),
                    u_inertia=0.0,
                    u_friction=0.0,
                    u_feedback=0.0,
                    u_extra=0.0,
                    u_total=0.0,
                    u_sent=0.0,
                    fresh=bool(fresh[k]),
                    slack=float(slack[k]),
                ),
            )
            assert rec.record(
                TRUTH_TOPIC,
                int(cycle_times[k]) + 1,
                DriveTruth(
                    cycle=k,
                    t=float(t[k]),
                    motor_position=0.0,
                    motor_velocity=0.0,
                    load_position=0.0,
                    load_velocity=0.0,
                    friction_force=0.0,
                    applied_force=0.0,
                    commanded_torque=0.0,
                    node_id=1,
                ),
            )
    inputs = {
        "t": t,
        "ref_velocity": ref_velocity,
        "pattern": pattern,
        "error": error,
        "velocity_error": velocity_error,
        "slack": slack,
        "fresh": fresh,
        "cycle_times": cycle_times,
        "sync_times": sync_times,
        "frames": frames,
    }
    return path, inputs


def test_analyze_equals_direct_computation(trial: tuple[Path, dict[str, Any]]) -> None:
    path, raw = trial
    report = analyze(read_recording(path), bitrate=500_000)
    finite_error = raw["error"][np.isfinite(raw["error"])]

    integrity = report.integrity
    assert report.file == str(path)
    assert integrity.truncated is False and integrity.problem == ""
    assert (integrity.cycles, integrity.truth_cycles) == (N, N)
    assert integrity.frames == len(raw["frames"]) == 3 * N + N // 100
    assert integrity.duration_s == pytest.approx(1.999)
    tracking = report.tracking
    assert tracking.peak_position_error_m == pytest.approx(12e-6)
    assert tracking.rms_position_error_m == pytest.approx(np.sqrt(np.mean(finite_error**2)))
    assert tracking.peak_velocity_error_m_per_s == pytest.approx(1e-4)

    expected = reversal_errors(raw["t"], raw["ref_velocity"], raw["error"], 0.1)
    reversals = report.reversals
    assert reversals.count == len(expected) == 8
    assert [r.t_s for r in reversals.each] == pytest.approx(
        [0.125 + 0.25 * i for i in range(8)], abs=1e-9
    )
    assert [r.peak_error_m for r in reversals.each] == pytest.approx(
        [r.peak_error_m for r in expected]
    )
    assert reversals.each[0].peak_error_m == pytest.approx(9e-6)
    assert reversals.each[0].t_peak_s == pytest.approx(0.130)
    assert reversals.worst_error_m == pytest.approx(12e-6)
    assert reversals.worst_t_s == pytest.approx(1.375, abs=1e-9)

    timing = report.timing
    assert timing.missed_deadlines == 3
    assert timing.min_slack_s == pytest.approx(-3e-4)
    assert (timing.stale_feedback_cycles, timing.longest_stale_run) == (5, 3)

    cycle_jitter = period_jitter(raw["cycle_times"])
    assert cycle_jitter is not None and timing.cycle_jitter_source == "cycle_log_time"
    assert timing.cycle_jitter.period_s == pytest.approx(cycle_jitter.nominal_s)
    assert timing.cycle_jitter.p50_s == pytest.approx(cycle_jitter.p50_s)
    assert timing.cycle_jitter.p99_s == pytest.approx(cycle_jitter.p99_s)
    assert timing.cycle_jitter.max_s == pytest.approx(cycle_jitter.max_s)
    assert 0 < cycle_jitter.max_s < 20e-6
    sync_jitter = period_jitter(raw["sync_times"])
    assert sync_jitter is not None and timing.sync_frames == N
    assert timing.sync_jitter.max_s == pytest.approx(sync_jitter.max_s)
    assert timing.sync_jitter.p99_s == pytest.approx(sync_jitter.p99_s)

    frames = raw["frames"]
    times = [log_time for log_time, _ in frames]
    span_s = (max(times) - min(times)) * 1e-9
    worst = sum(frame_bits(f.dlc, f.extended) for _, f in frames)
    nominal = sum(frame_bits(f.dlc, f.extended, worst_case_stuffing=False) for _, f in frames)
    bus = report.bus
    assert (bus.bits_worst, bus.bits_nominal) == (worst, nominal)
    assert bus.duration_s == pytest.approx(span_s)
    assert bus.bits_per_s_worst == pytest.approx(worst / span_s)
    assert bus.load_worst == pytest.approx(worst / span_s / 500_000)
    assert bus.load_nominal == pytest.approx(nominal / span_s / 500_000)
    assert bus.bitrate_bit_per_s == 500_000

    assert (report.recorder.written, report.recorder.dropped) == (len(frames) + 2 * N, 0)
    json.dumps(report.as_dict(), allow_nan=False)  # plain JSON values only


def _regions_by_hand(raw: dict[str, Any], window_s: float) -> list[dict[str, Any]]:
    """The zero-velocity regions of the recorded labels, one sample at a time."""
    t, labels, error = raw["t"], raw["pattern"], raw["error"]
    regions: list[dict[str, Any]] = []
    k = 0
    while k < len(labels):
        if not labels[k]:
            k += 1
            continue
        first = k
        while k + 1 < len(labels) and labels[k + 1]:
            k += 1
        inside = [
            (abs(error[i]), t[i])
            for i in range(len(t))
            if t[first] - window_s <= t[i] <= t[k] + window_s and not math.isnan(error[i])
        ]
        peak, t_peak = max(inside, key=lambda pair: pair[0])  # the first of equal peaks
        regions.append({"start_s": t[first], "end_s": t[k], "pattern": labels[k],
                        "peak_error_m": peak, "t_peak_s": t_peak})  # fmt: skip
        k += 1
    return regions


def test_zero_velocity_regions_equal_a_direct_computation(
    trial: tuple[Path, dict[str, Any]],
) -> None:
    """Each run of labelled cycles, its last label and the largest |error| within 0.1 s of
    it, as the recorded columns give them; and the report's line."""
    path, raw = trial
    report = analyze(read_recording(path))
    zero = report.zero_velocity
    expected = _regions_by_hand(raw, 0.1)
    assert zero.window_s == 0.1 and zero.count == len(expected) == 8
    for region, by_hand in zip(zero.each, expected, strict=True):
        assert region.pattern == by_hand["pattern"]
        assert region.start_s == pytest.approx(by_hand["start_s"])
        assert region.end_s == pytest.approx(by_hand["end_s"])
        assert region.peak_error_m == pytest.approx(by_hand["peak_error_m"])
        assert region.t_peak_s == pytest.approx(by_hand["t_peak_s"])
    # the regions straddle the reversals: 0.125 s (P2N), 0.375 s (N2P), ...
    assert [r.pattern for r in zero.each] == ["P2N", "N2P"] * 4
    middles = [0.5 * (by_hand["start_s"] + by_hand["end_s"]) for by_hand in expected]
    assert middles == pytest.approx([0.125 + 0.25 * i for i in range(8)], abs=1e-3)
    assert zero.each[0].peak_error_m == pytest.approx(9e-6)  # at 0.130 s
    assert zero.each[5].peak_error_m == pytest.approx(12e-6)  # at 1.360 s
    assert (zero.worst_error_m, zero.worst_pattern) == (pytest.approx(12e-6), "N2P")
    narrow = analyze(read_recording(path), zero_velocity_window_s=0.0).zero_velocity
    assert narrow.window_s == 0.0 and narrow.count == 8
    assert [r.peak_error_m for r in narrow.each] == pytest.approx(
        [r["peak_error_m"] for r in _regions_by_hand(raw, 0.0)]
    )
    line = next(x for x in format_report(report).splitlines() if x.startswith("zero velocity"))
    assert line.startswith("zero velocity       8 regions ±0.1 s: P2N 9 µm at 0.122 s, N2P ")
    assert "N2P 12 µm at 1.372 s" in line


def test_a_recording_without_patterns_has_no_zero_velocity_regions(tmp_path: Path) -> None:
    """Cycles recorded before they had a ``pattern`` analyse, with no region."""
    from mcap.writer import Writer

    from hil.recording import TOPICS

    path = tmp_path / "old.mcap"
    names = [
        f.name for f in TOPICS[CYCLE_TOPIC].fields if f.name not in ("pattern", "u_sent", "node_id")
    ]
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("hil.ControllerCycle", "jsonschema", b"{}")
        channel = writer.register_channel(CYCLE_TOPIC, "json", schema)
        for k in range(400):
            old: dict[str, Any] = {name: 0.0 for name in names}
            t = k * 1e-3
            old.update(cycle=k, t=t, fresh=True, torque=0.0, error=1e-6,
                       ref_velocity=0.01 * math.cos(20 * t))  # fmt: skip
            writer.add_message(channel, k, json.dumps(old).encode(), k)
        writer.finish()
    report = analyze(read_recording(path))
    assert report.reversals.count == 3  # what the velocity gives is still there
    zero = report.zero_velocity
    assert (zero.count, zero.each, zero.worst_error_m, zero.worst_pattern) == (0, (), None, None)
    assert "zero velocity       0 regions ±0.1 s" in format_report(report).splitlines()
    again = AnalysisResult.from_dict(json.loads(json.dumps(report.as_dict(), allow_nan=False)))
    assert again == report


#: The keys of ``hil analyze --json``, in the order of ``as_dict()`` (the flat dict of before
#: the typed result).
JSON_KEYS = [
    "file", "outcome", "outcome_text", "outcome_reason", "stopped_by", "planned_cycles",
    "fault_emcy_code", "fault_emcy_meaning",
    "truncated", "problem", "cycles", "truth_cycles", "frames", "duration_s",
    "peak_position_error_m", "rms_position_error_m", "peak_velocity_error_m_per_s",
    "reversal_window_s", "reversal_count", "worst_reversal_error_m", "worst_reversal_t_s",
    "reversal_velocity_error_m_per_s", "reversals",
    "zero_velocity_window_s", "zero_velocity_count", "worst_zero_velocity_error_m",
    "worst_zero_velocity_pattern", "zero_velocity_regions",
    "missed_deadlines", "min_slack_s", "stale_feedback_cycles", "longest_stale_run",
    "cycle_jitter_source", "cycle_period_s", "cycle_jitter_p50_s", "cycle_jitter_p99_s",
    "cycle_jitter_max_s", "sync_frames", "sync_period_s", "sync_jitter_p50_s",
    "sync_jitter_p99_s", "sync_jitter_max_s",
    "mode", "engine", "rate_hz",
    "bus_time_base", "bus_bitrate_bit_per_s", "bus_duration_s", "bus_bits_worst",
    "bus_bits_nominal", "bus_bits_per_s_worst", "bus_bits_per_s_nominal", "bus_load_worst",
    "bus_load_nominal",
    "recorder_written", "recorder_dropped", "recorder_rejected",
    "realtime_preflight", "realtime_preflight_rate_hz", "realtime_preflight_s",
    "realtime_preflight_period_s", "realtime_preflight_jitter_p50_s",
    "realtime_preflight_jitter_p99_s", "realtime_preflight_jitter_max_s",
    "realtime_wakeup_period_s", "realtime_wakeup_jitter_p50_s", "realtime_wakeup_jitter_p99_s",
    "realtime_wakeup_jitter_max_s", "realtime_missed_deadlines", "realtime_missed_fraction",
    "realtime_host_cpu", "realtime_host_scheduler", "realtime_host_memory", "realtime_host_gc",
]  # fmt: skip
REVERSAL_KEYS = ["t_s", "direction", "peak_error_m", "t_peak_s", "peak_velocity_error_m_per_s"]
REGION_KEYS = ["start_s", "end_s", "pattern", "peak_error_m", "t_peak_s"]


def test_the_json_has_exactly_the_keys_of_the_flat_dict(
    trial: tuple[Path, dict[str, Any]],
) -> None:
    path, _ = trial
    report = analyze(read_recording(path), bitrate=500_000)
    flat = report.as_dict()
    assert list(flat) == JSON_KEYS
    entries = flat["reversals"]
    assert isinstance(entries, list) and len(entries) == 8
    assert all(list(r) == REVERSAL_KEYS for r in entries)
    regions = flat["zero_velocity_regions"]
    assert isinstance(regions, list) and len(regions) == 8
    assert all(list(r) == REGION_KEYS for r in regions)
    assert [r["pattern"] for r in regions] == ["P2N", "N2P"] * 4
    assert flat["zero_velocity_count"] == 8 and flat["worst_zero_velocity_pattern"] == "N2P"
    # the flat values are the attributes'
    assert flat["peak_position_error_m"] == report.tracking.peak_position_error_m
    assert flat["reversal_count"] == report.reversals.count
    assert flat["cycle_jitter_p99_s"] == report.timing.cycle_jitter.p99_s
    assert flat["bus_load_worst"] == report.bus.load_worst
    assert flat["recorder_written"] == report.recorder.written
    # hil analyze --json prints that dict, keys sorted
    result = CliRunner().invoke(analyze_command, [str(path), "--json", "--bitrate", "500000"])
    assert result.exit_code == 0, result.output
    assert result.output == json.dumps(flat, indent=2, sort_keys=True) + "\n"
    assert sorted(json.loads(result.output)) == sorted(JSON_KEYS)


def test_the_json_reads_back_into_the_same_result(trial: tuple[Path, dict[str, Any]]) -> None:
    path, _ = trial
    report = analyze(read_recording(path))
    again = AnalysisResult.from_dict(json.loads(json.dumps(report.as_dict())))
    assert again == report
    broken = {**report.as_dict(), "cycles": "many"}
    with pytest.raises(ConfigError, match="'cycles': an integer, got 'many'"):
        AnalysisResult.from_dict(broken)
    missing = {k: v for k, v in report.as_dict().items() if k != "bus_time_base"}
    with pytest.raises(ConfigError, match=r"'bus_time_base'.*missing"):
        AnalysisResult.from_dict(missing)


def test_format_report_is_aligned_and_in_micrometres(trial: tuple[Path, dict[str, Any]]) -> None:
    path, _ = trial
    text = format_report(analyze(read_recording(path)))
    lines = text.splitlines()
    assert 8 <= len(lines) <= 15
    assert all(len(line) > 20 and line[19] == " " and line[20] != " " for line in lines)
    assert "peak 12.000 µm" in text and "3 missed" in text
    # written without a run record (as by a trial whose controller was killed): never complete
    assert "outcome             UNFINISHED: no run record" in text and "complete" not in text
    assert "file integrity      whole" in text
    # The same text from the report after a JSON round trip.
    flat = json.loads(json.dumps(analyze(read_recording(path)).as_dict()))
    again = format_report(AnalysisResult.from_dict(flat))
    assert again == text


def test_truncated_or_empty_recordings_still_analyse(
    trial: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    path, _ = trial
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    report = analyze(read_recording(cut))
    assert report.integrity.truncated is True
    assert "no summary or footer" in report.integrity.problem
    assert 0 < report.integrity.cycles < N
    assert report.recorder.written is None  # the final metadata record was lost
    assert "TRUNCATED" in format_report(report)

    cut.write_bytes(data[:200])
    empty = analyze(read_recording(cut))
    assert empty.integrity.cycles == 0 and empty.integrity.frames == 0
    assert empty.tracking.peak_position_error_m is None and empty.bus.load_worst is None
    json.dumps(empty.as_dict(), allow_nan=False)
    assert "n/a" in format_report(empty)
