"""The controller side's supervision on numbers: each limit trips exactly beyond its value with
a reason naming the limit, the value and the cycle; the soft start and the slew limit shape the
force as their ramps say, and leave a force within them untouched; the defaults follow their
rules from the plant and the reference."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from hil.control.supervisor import (
    AxisSupervisor,
    DeadlineMonitor,
    Limits,
    default_limits,
    tripped_on,
)
from kernel.errors import ConfigError

H = 1.0 / 2500.0
PEAK = 837.8  # N: the HapticMaster's amplifier at the nut
MASS = 22.09  # kg
LIMITS = default_limits(
    h=H, peak_force=PEAK, mass=MASS, span=(-0.2, 0.0), peak_velocity=0.1,
    position_limits=(-0.25, 0.05),
)  # fmt: skip


def _axis(**changes: float) -> AxisSupervisor:
    return AxisSupervisor(replace(LIMITS, **changes), H, PEAK, node_id=3)


def test_the_defaults_follow_their_rules_from_the_plant_and_the_reference() -> None:
    # 10 % of the 0.2 m span (the margin to the position limits, 50 mm, allows 25 mm)
    assert LIMITS.following_error == pytest.approx(0.020)
    # 1.25 x 0.1 m/s + the speed 10 cycles of the peak force give the mass
    assert LIMITS.velocity == pytest.approx(0.125 + 10 * H * PEAK / MASS)
    assert LIMITS.force_slew == pytest.approx(PEAK * 2500.0)
    assert (LIMITS.stale_cycles, LIMITS.missed_deadlines) == (5, 5)
    assert (LIMITS.stale_fraction, LIMITS.missed_fraction, LIMITS.window) == (0.2, 0.2, 0.1)
    assert LIMITS.soft_start == 0.01
    tight = default_limits(
        h=H, peak_force=PEAK, mass=MASS, span=(0.0, 0.02), peak_velocity=0.0,
        position_limits=(-0.003, 0.03),
    )  # fmt: skip
    assert tight.following_error == pytest.approx(0.0015)  # half the 3 mm margin, under 2 mm
    hold = default_limits(h=H, peak_force=PEAK, mass=MASS, span=(0.0, 0.0), peak_velocity=0.0)
    assert hold.following_error == 1e-3  # the floor
    assert hold.velocity == pytest.approx(10 * H * PEAK / MASS)  # never 0: never off
    # an excitation that slides the axis 1 mm with the feedback off (a break-away ramp): 3 mm,
    # not the hold's 1 mm floor nor 10 % of a span; still at most half the margin
    ramp = default_limits(h=H, peak_force=PEAK, mass=MASS, span=(0.0, 0.2), peak_velocity=0.0,
                          free_travel=1e-3)  # fmt: skip
    assert ramp.following_error == pytest.approx(3e-3)
    near = default_limits(h=H, peak_force=PEAK, mass=MASS, span=(0.0, 0.0), peak_velocity=0.0,
                          position_limits=(-0.004, 0.05), free_travel=1e-3)  # fmt: skip
    assert near.following_error == pytest.approx(2e-3)


def test_a_limit_is_refused_when_it_would_switch_supervision_off() -> None:
    with pytest.raises(ConfigError, match="following_error"):
        replace(LIMITS, following_error=0.0)
    with pytest.raises(ConfigError, match="stale_fraction"):
        replace(LIMITS, stale_fraction=1.5)
    with pytest.raises(ConfigError, match="missed_deadlines"):
        replace(LIMITS, missed_deadlines=0)
    with pytest.raises(ConfigError, match="force_slew"):
        replace(LIMITS, force_slew=math.inf)


def test_the_following_error_trips_just_beyond_its_limit_naming_it_the_value_and_the_cycle() -> (
    None
):
    axis = _axis(following_error=1e-3)
    assert axis.check(0, 0.0, -0.999e-3, 0.0, True, 1.0) == ""
    reason = axis.check(7, 0.0, -1.0015e-3, 0.0, True, 1.0)
    assert reason == (
        "supervision: node 3: following error 1001.50 µm beyond 1000.00 µm "
        "(limits.following_error) at cycle 7"
    )
    assert _axis().check(0, math.nan, 0.0, 0.0, True, 1.0).startswith("supervision")


def test_the_velocity_trips_beyond_its_limit_either_way() -> None:
    axis = _axis(velocity=0.2)
    assert axis.check(0, 0.0, 0.0, -0.2, True, 0.0) == ""
    assert "velocity -200.10 mm/s beyond 200.00 mm/s (limits.velocity) at cycle 1" in axis.check(
        1, 0.0, 0.0, -0.2001, True, 0.0
    )


def test_stale_feedback_trips_after_the_limit_of_cycles_in_a_row() -> None:
    axis = _axis(stale_cycles=5, stale_fraction=1.0)
    for k in range(5):
        assert axis.check(k, 0.0, 0.0, 0.0, False, 0.0) == ""
    assert axis.check(5, 0.0, 0.0, 0.0, True, 0.0) == ""  # a fresh one starts again
    for k in range(6, 11):
        assert axis.check(k, 0.0, 0.0, 0.0, False, 0.0) == ""
    assert "6 cycles in a row (limits.stale_cycles 5) at cycle 11" in axis.check(
        11, 0.0, 0.0, 0.0, False, 0.0
    )


def test_stale_feedback_trips_beyond_its_share_of_the_window() -> None:
    axis = _axis(stale_fraction=0.2, window=0.01)  # 25 cycles
    stale = [k % 4 == 0 for k in range(200)]  # 7 of 25 (28 %) at the window's first fill
    verdicts = [axis.check(k, 0.0, 0.0, 0.0, not s, 0.0) for k, s in enumerate(stale)]
    first = next(k for k, v in enumerate(verdicts) if v)
    assert first == 24  # the window is full at the 25th cycle
    assert (
        "28% of the last 25 cycles without fresh feedback (limits.stale_fraction 20%)"
        in (verdicts[first])
    )
    axis = _axis(stale_fraction=0.2, window=0.01)
    every_fifth = [axis.check(k, 0.0, 0.0, 0.0, k % 5 != 0, 0.0) for k in range(200)]
    assert not any(every_fifth)  # 5 of 25 is 20 %: at the limit, not beyond


def test_a_non_finite_force_trips() -> None:
    assert "non-finite force (nan N)" in _axis().check(2, 0.0, 0.0, 0.0, True, math.nan)


def test_within_the_soft_start_and_the_slew_limit_the_force_is_sent_unchanged() -> None:
    axis = _axis()
    forces = [0.1 * k + 1e-9 * k**2 for k in range(100)]
    assert [axis.shape(k, f, f / 2) for k, f in enumerate(forces)] == forces


def test_the_soft_start_ramps_the_feedbacks_share_in_and_passes_the_planned_force() -> None:
    axis = _axis(soft_start=0.004)  # 10 cycles
    planned, share = 30.0, 500.0
    sent = [axis.shape(k, planned + share, share) for k in range(12)]
    expected = [planned + min(share, PEAK * (k + 1) / 10) for k in range(12)]
    assert sent == pytest.approx(expected, rel=1e-12)
    assert sent[0] == pytest.approx(30.0 + 83.78) and sent[-1] == planned + share
    axis = _axis(soft_start=0.004)
    assert axis.shape(0, -600.0, -620.0) == pytest.approx(20.0 - 83.78)  # either sign


def test_the_slew_limit_ramps_a_step_at_its_rate() -> None:
    axis = _axis(force_slew=10_000.0)  # 4 N a cycle
    sent = [axis.shape(k, 50.0, 0.0) for k in range(15)]
    assert sent == pytest.approx([min(50.0, 4.0 * (k + 1)) for k in range(15)])
    down = [axis.shape(k, -10.0, 0.0) for k in range(15, 32)]
    assert down == pytest.approx([max(-10.0, 50.0 - 4.0 * (k + 1)) for k in range(17)])


def test_missed_deadlines_trip_after_the_limit_in_a_row_counting_skipped_periods() -> None:
    monitor = DeadlineMonitor(replace(LIMITS, missed_fraction=1.0), rate=2500.0)
    assert [monitor.cycle_ended(k, 1) for k in range(5)] == [""] * 5
    assert monitor.cycle_ended(5, 0) == ""
    assert monitor.cycle_ended(6, 5) == ""
    assert monitor.cycle_ended(7, 1) == (
        "supervision: 6 deadlines missed in a row (limits.missed_deadlines 5) at cycle 7"
    )
    one_long_stall = DeadlineMonitor(replace(LIMITS, missed_fraction=1.0), rate=2500.0)
    assert "8 deadlines missed in a row" in one_long_stall.cycle_ended(0, 8)


def test_missed_deadlines_trip_beyond_their_share_of_the_windows_periods() -> None:
    limits = replace(LIMITS, window=0.01, missed_deadlines=100)  # 25 periods
    monitor = DeadlineMonitor(limits, rate=2500.0)
    verdicts = [monitor.cycle_ended(k, 1 if k % 5 == 0 else 0) for k in range(300)]
    assert not any(verdicts)  # one in five: 20 %, at the limit
    monitor = DeadlineMonitor(limits, rate=2500.0)
    # a stall of 4 periods every 10 cycles: 8 of 25 periods (32 %) once the window is full
    verdicts = [monitor.cycle_ended(k, 4 if k % 10 == 9 else 0) for k in range(300)]
    first = next(k for k, v in enumerate(verdicts) if v)
    assert first == 19
    assert (
        "32% of the last 25 periods missed their deadline (limits.missed_fraction 20%)"
        in (verdicts[first])
    )


def test_limits_hold_whole_numbers_of_cycles() -> None:
    with pytest.raises(ConfigError, match="stale_cycles"):
        Limits(**{**LIMITS.__dict__, "stale_cycles": 2.5})


def test_a_trip_is_known_by_the_limit_it_names_and_only_by_it() -> None:
    """tripped_on reads a trip's reason, also quoted in another message, by its [limits] key:
    a following-error trip is one, a velocity trip is not, the drive's own fault text is not."""
    supervisor = AxisSupervisor(replace(LIMITS, following_error=1e-3), 1e-3, 100.0, 1)
    following = supervisor.check(7, 0.0, 2e-3, 0.0, True, 0.0)
    assert tripped_on(following, "following_error")
    assert tripped_on(f"a completed run, got aborted ({following})", "following_error")
    assert not tripped_on(following, "velocity") and not tripped_on(following, "following")
    stale = AxisSupervisor(replace(LIMITS, stale_cycles=2), 1e-3, 100.0, 1)
    reasons = [stale.check(k, 0.0, 0.0, 0.0, False, 0.0) for k in range(3)]
    assert reasons[:2] == ["", ""] and tripped_on(reasons[2], "stale_cycles")
    assert not tripped_on("node 1: drive faulted (limits.following_error)", "following_error")
