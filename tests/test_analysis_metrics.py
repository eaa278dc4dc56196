"""Metrics on synthetic arrays with answers known by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.analysis.metrics import (
    bus_load,
    feedback_losses,
    missed_deadlines,
    peak_abs,
    percentile,
    period_jitter,
    reversal_errors,
    rms,
    slack_jitter,
    worst_reversal,
    worst_zero_velocity,
    zero_velocity_regions,
)
from kernel.errors import ConfigError


def test_peak_and_rms_of_a_sine_error() -> None:
    # 4 whole periods, 100 samples each, amplitude 5 um; samples hit the peaks exactly.
    n = 400
    k = np.arange(n)
    error = 5e-6 * np.sin(2 * np.pi * k / 100)
    assert peak_abs(error) == pytest.approx(5e-6, rel=1e-12)
    assert rms(error) == pytest.approx(5e-6 / math.sqrt(2), rel=1e-12)
    assert rms(np.full(3, -2.0)) == 2.0


def test_nan_samples_are_left_out() -> None:
    assert peak_abs([math.nan, -3.0, 2.0]) == 3.0
    assert rms([math.nan, 3.0, 4.0]) == pytest.approx(math.sqrt(12.5))
    assert math.isnan(peak_abs([math.nan])) and math.isnan(rms([]))


def test_nearest_rank_percentile() -> None:
    values = [5.0, 1.0, 4.0, 2.0, 3.0]
    assert percentile(values, 50) == 3.0
    assert percentile(values, 99) == 5.0
    assert percentile(values, 20) == 1.0
    assert percentile(values, 21) == 2.0


def _cosine_trial(dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, 1.0, dt)
    return t, 0.02 * np.cos(2 * np.pi * t)  # reversals at t = 0.25 s (to -) and 0.75 s (to +)


def test_reversals_of_a_cosine_and_the_error_around_them() -> None:
    t, v = _cosine_trial()
    error = np.zeros_like(t)
    error[300] = -5e-6  # 0.300 s: 50 ms after the first reversal
    error[670] = 3e-6  # 0.670 s: 80 ms before the second
    error[500] = 10e-6  # 0.500 s: outside both +-0.1 s windows
    error[880] = 20e-6  # 0.880 s: 130 ms after the second, outside
    reversals = reversal_errors(t, v, error, window_s=0.1)
    assert [r.direction for r in reversals] == [-1, +1]
    assert [r.t_s for r in reversals] == pytest.approx([0.25, 0.75], abs=1e-9)
    assert [r.index for r in reversals] == [251, 751]
    assert [r.peak_error_m for r in reversals] == [5e-6, 3e-6]
    assert [r.t_peak_s for r in reversals] == pytest.approx([0.3, 0.67])
    assert reversals[0].window_start_s == pytest.approx(0.15)
    assert reversals[0].window_end_s == pytest.approx(0.35)
    worst = worst_reversal(reversals)
    assert worst is reversals[0]
    # A wider window takes in the 10 um at 0.5 s for both, and the 20 um at 0.88 s.
    wide = reversal_errors(t, v, error, window_s=0.26)
    assert [r.peak_error_m for r in wide] == [10e-6, 20e-6]


def test_zero_crossing_between_samples_is_interpolated() -> None:
    t = np.arange(0.0005, 1.0, 1e-3)  # no sample at the crossings
    v = 0.02 * np.cos(2 * np.pi * t)
    reversals = reversal_errors(t, v, np.zeros_like(t))
    assert [r.t_s for r in reversals] == pytest.approx([0.25, 0.75], abs=1e-9)
    assert [r.index for r in reversals] == [250, 750]
    assert reversals[0].window_start_s == pytest.approx(0.15, abs=1e-9)


def test_a_stop_between_the_directions_is_one_reversal_with_a_wider_window() -> None:
    t = np.arange(0.0, 1.0, 1e-3)
    v = np.where(t < 0.4, 0.01, np.where(t < 0.6 - 1e-9, 0.0, -0.01))
    error = np.zeros_like(t)
    error[650] = 7e-6  # 50 ms after the stop ends: inside
    error[250] = 9e-6  # 150 ms before the stop: outside
    [reversal] = reversal_errors(t, v, error, window_s=0.1)
    assert reversal.direction == -1 and reversal.index == 600
    assert reversal.t_s == pytest.approx(0.4995)
    assert (reversal.window_start_s, reversal.window_end_s) == pytest.approx((0.3, 0.699))
    assert reversal.peak_error_m == 7e-6 and reversal.t_peak_s == pytest.approx(0.65)


def test_starting_from_rest_and_noise_in_the_deadband_are_no_reversals() -> None:
    t = np.arange(0.0, 0.5, 1e-3)
    v = np.where(t < 0.1, 0.0, 0.01)
    v[:100] = 1e-12 * np.sin(np.arange(100))  # dither around zero before starting
    assert reversal_errors(t, v, np.zeros_like(t)) == []
    assert worst_reversal([]) is None


def test_all_nan_error_in_a_window() -> None:
    t, v = _cosine_trial()
    [first, _] = reversal_errors(t, v, np.full_like(t, math.nan))
    assert math.isnan(first.peak_error_m) and math.isnan(first.t_peak_s)


def test_reversal_arguments_are_checked() -> None:
    with pytest.raises(ConfigError):
        reversal_errors([0.0, 1.0], [1.0, -1.0], [0.0], window_s=0.1)
    with pytest.raises(ConfigError):
        reversal_errors([0.0], [1.0], [0.0], window_s=-1.0)


def test_zero_velocity_regions_are_runs_of_labels_named_by_their_last() -> None:
    """Runs of labelled samples (1 ms apart): a stop relabelled P2N -> P2P, a one-sample
    reversal, a region at the very end; the error is searched in each widened by 5 ms."""
    t = np.arange(40) * 1e-3
    labels = [""] * 40
    labels[5:12] = ["P2N"] * 4 + ["P2P"] * 3
    labels[20] = "N2P"
    labels[37:] = ["N2N"] * 3
    error = np.zeros(40)
    error[[2, 16, 25, 33]] = [-4e-6, 3e-6, -5e-6, 9e-6]  # 2 and 16: inside 5 ms of the stop
    error[36] = math.nan
    regions = zero_velocity_regions(t, labels, error, window_s=0.005)
    assert [(r.start, r.end, r.pattern) for r in regions] == [
        (5, 11, "P2P"), (20, 20, "N2P"), (37, 39, "N2N")
    ]  # fmt: skip
    stop, reversal, end = regions
    assert (stop.start_s, stop.end_s) == pytest.approx((0.005, 0.011))
    assert (stop.window_start_s, stop.window_end_s) == pytest.approx((0.0, 0.016))
    assert stop.peak_error_m == 4e-6 and stop.t_peak_s == pytest.approx(0.002)
    assert reversal.peak_error_m == 5e-6 and reversal.t_peak_s == pytest.approx(0.025)
    assert end.peak_error_m == 9e-6 and end.t_peak_s == pytest.approx(0.033)  # NaN left out
    assert worst_zero_velocity(regions) is end
    assert zero_velocity_regions(t, labels, error, window_s=0.0)[0].peak_error_m == 0.0


def test_no_labels_no_regions_and_the_arguments_are_checked() -> None:
    assert zero_velocity_regions([0.0, 1e-3], ["", ""], [1e-6, 2e-6]) == []
    assert zero_velocity_regions([], [], []) == []
    assert worst_zero_velocity([]) is None
    [region] = zero_velocity_regions([0.0, 1e-3], ["P2N", "P2N"], [math.nan, math.nan])
    assert math.isnan(region.peak_error_m) and math.isnan(region.t_peak_s)
    assert worst_zero_velocity([region]) is None
    with pytest.raises(ConfigError, match="one length"):
        zero_velocity_regions([0.0, 1.0], ["P2N"], [0.0, 0.0])
    with pytest.raises(ConfigError, match="window_s"):
        zero_velocity_regions([0.0], ["P2N"], [0.0], window_s=-1.0)


def test_missed_deadlines_count_negative_slack_only() -> None:
    assert missed_deadlines([1e-4, -1e-6, math.nan, -2e-3, 0.0]) == 2
    assert missed_deadlines([math.nan] * 3) == 0


def test_period_jitter_from_event_times() -> None:
    deviations_us = [0, 3, -1, 2, 0, -7, 1]  # of each interval from 1 ms
    times = [0]
    for d in deviations_us:
        times.append(times[-1] + 1_000_000 + d * 1000)
    stats = period_jitter(np.array(times), nominal_period_s=1e-3)
    assert stats is not None and stats.samples == 7
    # |dev| sorted: 0 0 1 1 2 3 7 (us): nearest rank p50 = 4th = 1 us, p99 = 7th = 7 us.
    assert stats.p50_s == pytest.approx(1e-6)
    assert stats.p99_s == pytest.approx(7e-6) and stats.max_s == pytest.approx(7e-6)
    median = period_jitter(np.array(times))
    assert median is not None and median.nominal_s == pytest.approx(1e-3)
    assert period_jitter(np.array([5])) is None


def test_slack_jitter_is_spread_around_the_median() -> None:
    stats = slack_jitter([3e-4, 5e-4, 4e-4, math.nan, 4e-4])
    assert stats is not None and stats.nominal_s == pytest.approx(4e-4)
    assert stats.max_s == pytest.approx(1e-4) and stats.samples == 4
    assert slack_jitter([math.nan, math.nan]) is None


def test_feedback_losses() -> None:
    fresh = [True, False, False, True, False, True, False, False, False]
    losses = feedback_losses(fresh)
    assert (losses.stale_cycles, losses.longest_run) == (6, 3)
    assert feedback_losses([True, True]).stale_cycles == 0
    assert feedback_losses([]).longest_run == 0


def test_bus_load_of_a_known_frame_list() -> None:
    # Hand count, CAN 2.0 (see hil.bus.load): stuffed part g + 8n (g = 34 base, 54 extended),
    # worst-case stuff bits floor((g + 8n - 1) / 4), 13 bits of tail.
    #   SYNC, base, 0 bytes:        34 + 0  + 8  + 13 =  55 worst,  47 nominal
    #   base, 8 bytes:              34 + 64 + 24 + 13 = 135 worst, 111 nominal
    #   extended, 4 bytes:          54 + 32 + 21 + 13 = 120 worst,  99 nominal
    #   remote, base, DLC 8:        no data bytes     =  55 worst,  47 nominal
    #   base, DLC 15 (= 8 bytes):                      135 worst, 111 nominal
    stats = bus_load(
        dlc=[0, 8, 4, 8, 15],
        extended=[False, False, True, False, False],
        remote=[False, False, False, True, False],
        duration_s=1e-3,
        bitrate=1_000_000,
    )
    assert (stats.frames, stats.bits_worst, stats.bits_nominal) == (5, 500, 415)
    assert stats.bits_per_s_worst == pytest.approx(500_000)
    assert stats.bits_per_s_nominal == pytest.approx(415_000)
    assert stats.load_worst == pytest.approx(0.5) and stats.load_nominal == pytest.approx(0.415)


def test_bus_load_edge_cases() -> None:
    empty = bus_load([], [], [], 0.0, 500_000)
    assert empty.bits_worst == 0 and math.isnan(empty.load_worst)
    with pytest.raises(ConfigError):
        bus_load([1], [False], [False], 1.0, 0)
    with pytest.raises(ConfigError):
        bus_load([-1], [False], [False], 1.0, 1000)
    with pytest.raises(ConfigError):
        bus_load([1, 2], [False], [False], 1.0, 1000)


def test_reversal_windows_report_the_velocity_error_peak_in_the_window_only() -> None:
    t = np.arange(0.0, 2.0, 0.001)
    v = np.where(t < 1.0, 0.05, -0.05)  # one reversal at t = 1 s
    velocity_error = np.zeros_like(t)
    velocity_error[(t > 0.3) & (t < 0.31)] = 0.009  # outside the ±0.1 s window
    velocity_error[(t > 1.05) & (t < 1.06)] = -0.002  # inside
    [rev] = reversal_errors(t, v, np.zeros_like(t), 0.1, velocity_error=velocity_error)
    assert rev.peak_velocity_error_m_per_s == pytest.approx(0.002)
    [rev] = reversal_errors(t, v, np.zeros_like(t), 0.1)
    assert math.isnan(rev.peak_velocity_error_m_per_s)
    with pytest.raises(ConfigError, match="velocity_error"):
        reversal_errors(t, v, np.zeros_like(t), 0.1, velocity_error=np.zeros(3))
