"""002's reversal trajectory: shape, bounds, continuity, derivatives and the reversals."""

from __future__ import annotations

import numpy as np
import pytest

from hil.reference import ReversalTrajectory
from kernel.errors import ConfigError

REF = ReversalTrajectory()  # 002's numbers


def sampled(ref: ReversalTrajectory, times: np.ndarray) -> tuple[np.ndarray, ...]:
    samples = [ref.sample(float(t)) for t in times]
    return (
        np.array([s.position for s in samples]),
        np.array([s.velocity for s in samples]),
        np.array([s.acceleration for s in samples]),
    )


def test_bounds_are_002s() -> None:
    assert REF.duration == pytest.approx(12.0, abs=1e-12)
    x, v, a = sampled(REF, np.linspace(0.0, REF.duration, 24001))
    assert np.max(np.abs(v)) == pytest.approx(0.1, abs=1e-12)
    assert np.min(x) == pytest.approx(-0.2, abs=1e-12)
    assert np.max(x) == pytest.approx(0.0, abs=1e-12)
    assert np.all(x >= -0.2 - 1e-12) and np.all(x <= 1e-12)
    assert set(np.round(a, 12)) <= {-0.1, 0.0, 0.1}


def test_phases_and_reversal_times() -> None:
    starts = [p.start for p in REF.phases]
    assert starts == pytest.approx([0, 1, 2, 4, 5, 7, 8, 10, 11], abs=1e-12)
    assert REF.reversal_times == pytest.approx((3.0, 6.0, 9.0), abs=1e-12)
    assert REF.cruise_time == pytest.approx(1.0)
    assert REF.bottom == pytest.approx(-0.2)


def test_position_and_velocity_are_continuous_at_every_phase_boundary() -> None:
    eps = 1e-9
    for p in REF.phases[1:]:
        before, at = REF.sample(p.start - eps), REF.sample(p.start)
        assert at.position == pytest.approx(before.position, abs=1e-9)
        assert at.velocity == pytest.approx(before.velocity, abs=1e-9)
    # and the end of each phase, from its own formula, is the start of the next
    for p, q in zip(REF.phases, REF.phases[1:], strict=False):
        d = p.end - p.start
        assert p.position + p.velocity * d + 0.5 * p.acceleration * d * d == pytest.approx(
            q.position, abs=1e-15
        )
        assert p.velocity + p.acceleration * d == pytest.approx(q.velocity, abs=1e-15)
    assert REF.sample(0.0).velocity == 0.0
    end = REF.sample(REF.duration - 1e-9)
    assert end.position == pytest.approx(0.0, abs=1e-12) and abs(end.velocity) < 1e-9


def test_numerical_derivatives_match_velocity_and_acceleration() -> None:
    d = 1e-4
    t = np.linspace(d, REF.duration - d, 6001)
    x_hi, v_hi, _ = sampled(REF, t + d)
    x_lo, v_lo, _ = sampled(REF, t - d)
    _, v, a = sampled(REF, t)
    # central differences are exact on quadratics; near a boundary the error is below a d
    np.testing.assert_allclose((x_hi - x_lo) / (2 * d), v, atol=0.1 * d)
    away = np.min(np.abs(t[:, None] - np.array([p.start for p in REF.phases])), axis=1) > 2 * d
    np.testing.assert_allclose(((v_hi - v_lo) / (2 * d))[away], a[away], atol=1e-9)


def test_velocity_changes_sign_exactly_at_constant_acceleration() -> None:
    for k, t in enumerate(REF.reversal_times):
        at = REF.sample(t)
        assert abs(at.velocity) < 1e-15
        before, after = REF.sample(t - 0.5), REF.sample(t + 0.5)
        sign = 1.0 if k % 2 == 0 else -1.0  # N2P at the bottom, P2N at the top
        assert sign * before.velocity < 0.0 < sign * after.velocity
        assert before.acceleration == after.acceleration == at.acceleration == 0.1 * sign
        assert at.position == pytest.approx(-0.2 if sign > 0 else 0.0, abs=1e-15)


def test_rest_outside_the_trajectory() -> None:
    for t in (-1.0, REF.duration, REF.duration + 5.0):
        s = REF.sample(t)
        assert (s.position, s.velocity, s.acceleration) == (0.0, 0.0, 0.0)


def test_parameters() -> None:
    one = ReversalTrajectory(cycles=1, top=0.05)
    assert one.duration == pytest.approx(6.0)
    assert one.reversal_times == pytest.approx((3.0,))
    assert one.sample(3.0).position == pytest.approx(-0.15)
    tight = ReversalTrajectory(peak_velocity=0.05, acceleration=0.1, stroke=0.025)
    assert tight.cruise_time == 0.0
    assert all(p.acceleration != 0.0 for p in tight.phases)  # no zero-length cruise phases
    with pytest.raises(ConfigError) as info:
        ReversalTrajectory(stroke=0.05)
    assert info.value.key == "stroke" and "0.1 m" in info.value.expected
    for kwargs, key in (({"cycles": 0}, "cycles"), ({"acceleration": 0.0}, "acceleration")):
        with pytest.raises(ConfigError) as info:
            ReversalTrajectory(**kwargs)
        assert info.value.key == key
