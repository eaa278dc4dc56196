"""analyze() on a recorded synthetic trial equals the metrics computed directly from the
records that went in; format_report() prints them for humans."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil.analysis import analyze, format_report
from hil.analysis.metrics import period_jitter, reversal_errors
from hil.bus.load import frame_bits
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

N = 2000
PERIOD_NS = 1_000_000
START_NS = 1_750_000_000_000_000_000


@pytest.fixture(scope="module")
def trial(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """A 2 s trial at 1 kHz: 2 Hz cosine reference velocity (8 reversals), a known error,
    jittered cycle and SYNC times, some late cycles and lost feedback; and the raw inputs."""
    rng = np.random.default_rng(7)
    path = tmp_path_factory.mktemp("analysis") / "trial.mcap"
    t = np.arange(N) * 1e-3
    ref_velocity = 0.05 * np.cos(2 * np.pi * 2.0 * t)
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
                    ref_acceleration=0.0,
                    position=0.0,
                    velocity=0.0,
                    error=float(error[k]),
                    velocity_error=float(velocity_error[k]),
                    u_inertia=0.0,
                    u_friction=0.0,
                    u_feedback=0.0,
                    u_extra=0.0,
                    u_total=0.0,
                    torque=0.0,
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

    assert report["file"] == str(path)
    assert report["truncated"] is False and report["problem"] == ""
    assert (report["cycles"], report["truth_cycles"]) == (N, N)
    assert report["frames"] == len(raw["frames"]) == 3 * N + N // 100
    assert report["duration_s"] == pytest.approx(1.999)
    assert report["peak_position_error_m"] == pytest.approx(12e-6)
    assert report["rms_position_error_m"] == pytest.approx(np.sqrt(np.mean(finite_error**2)))
    assert report["peak_velocity_error_m_per_s"] == pytest.approx(1e-4)

    expected = reversal_errors(raw["t"], raw["ref_velocity"], raw["error"], 0.1)
    assert report["reversal_count"] == len(expected) == 8
    assert [r["t_s"] for r in report["reversals"]] == pytest.approx(
        [0.125 + 0.25 * i for i in range(8)], abs=1e-9
    )
    assert [r["peak_error_m"] for r in report["reversals"]] == pytest.approx(
        [r.peak_error_m for r in expected]
    )
    assert report["reversals"][0]["peak_error_m"] == pytest.approx(9e-6)
    assert report["reversals"][0]["t_peak_s"] == pytest.approx(0.130)
    assert report["worst_reversal_error_m"] == pytest.approx(12e-6)
    assert report["worst_reversal_t_s"] == pytest.approx(1.375, abs=1e-9)

    assert report["missed_deadlines"] == 3
    assert report["min_slack_s"] == pytest.approx(-3e-4)
    assert (report["stale_feedback_cycles"], report["longest_stale_run"]) == (5, 3)

    cycle_jitter = period_jitter(raw["cycle_times"])
    assert cycle_jitter is not None and report["cycle_jitter_source"] == "cycle_log_time"
    assert report["cycle_period_s"] == pytest.approx(cycle_jitter.nominal_s)
    assert report["cycle_jitter_p50_s"] == pytest.approx(cycle_jitter.p50_s)
    assert report["cycle_jitter_p99_s"] == pytest.approx(cycle_jitter.p99_s)
    assert report["cycle_jitter_max_s"] == pytest.approx(cycle_jitter.max_s)
    assert 0 < cycle_jitter.max_s < 20e-6
    sync_jitter = period_jitter(raw["sync_times"])
    assert sync_jitter is not None and report["sync_frames"] == N
    assert report["sync_jitter_max_s"] == pytest.approx(sync_jitter.max_s)
    assert report["sync_jitter_p99_s"] == pytest.approx(sync_jitter.p99_s)

    frames = raw["frames"]
    times = [log_time for log_time, _ in frames]
    span_s = (max(times) - min(times)) * 1e-9
    worst = sum(frame_bits(f.dlc, f.extended) for _, f in frames)
    nominal = sum(frame_bits(f.dlc, f.extended, worst_case_stuffing=False) for _, f in frames)
    assert (report["bus_bits_worst"], report["bus_bits_nominal"]) == (worst, nominal)
    assert report["bus_duration_s"] == pytest.approx(span_s)
    assert report["bus_bits_per_s_worst"] == pytest.approx(worst / span_s)
    assert report["bus_load_worst"] == pytest.approx(worst / span_s / 500_000)
    assert report["bus_load_nominal"] == pytest.approx(nominal / span_s / 500_000)
    assert report["bus_bitrate_bit_per_s"] == 500_000

    assert (report["recorder_written"], report["recorder_dropped"]) == (len(frames) + 2 * N, 0)
    json.dumps(report, allow_nan=False)  # plain JSON values only


def test_format_report_is_aligned_and_in_micrometres(trial: tuple[Path, dict[str, Any]]) -> None:
    path, _ = trial
    text = format_report(analyze(read_recording(path)))
    lines = text.splitlines()
    assert 8 <= len(lines) <= 15
    assert all(len(line) > 20 and line[19] == " " and line[20] != " " for line in lines)
    assert "peak 12.000 µm" in text and "complete" in text and "3 missed" in text
    # The same text from the report after a JSON round trip.
    again = format_report(json.loads(json.dumps(analyze(read_recording(path)))))
    assert again == text


def test_truncated_or_empty_recordings_still_analyse(
    trial: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    path, _ = trial
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    report = analyze(read_recording(cut))
    assert report["truncated"] is True and "no summary or footer" in str(report["problem"])
    assert 0 < int(report["cycles"]) < N  # type: ignore[call-overload]
    assert report["recorder_written"] is None  # the final metadata record was lost
    assert "TRUNCATED" in format_report(report)

    cut.write_bytes(data[:200])
    empty = analyze(read_recording(cut))
    assert empty["cycles"] == 0 and empty["frames"] == 0
    assert empty["peak_position_error_m"] is None and empty["bus_load_worst"] is None
    json.dumps(empty, allow_nan=False)
    assert "n/a" in format_report(empty)
