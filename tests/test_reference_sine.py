"""The sine reference that starts at rest: 000's 10 mm amplitude at 1 and 5 m/min."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.reference import SineReference
from kernel.errors import ConfigError


@pytest.mark.parametrize("feed_m_per_min", [1.0, 5.0])
def test_amplitude_and_peak_velocity(feed_m_per_min: float) -> None:
    v_peak = feed_m_per_min / 60.0
    ref = SineReference(0.01, v_peak, cycles=2, offset=-0.01)
    t = np.linspace(0.0, ref.duration, 20001)
    s = [ref.sample(float(x)) for x in t]
    x = np.array([p.position for p in s])
    v = np.array([p.velocity for p in s])
    a = np.array([p.acceleration for p in s])
    assert np.min(x) == pytest.approx(-0.01, abs=1e-12)
    assert np.max(x) == pytest.approx(0.01, abs=1e-9)
    assert np.max(np.abs(v)) == pytest.approx(v_peak, rel=1e-6)
    assert np.max(np.abs(a)) == pytest.approx(ref.peak_acceleration, rel=1e-12)
    assert ref.period == pytest.approx(2 * math.pi * 0.01 / v_peak)
    assert ref.duration == pytest.approx(2 * ref.period)


def test_starts_at_rest_and_derivatives_agree() -> None:
    ref = SineReference(0.01, 1.0 / 12.0, duration=1.0)
    start = ref.sample(0.0)
    assert (start.position, start.velocity) == (0.0, 0.0)
    before = ref.sample(-0.1)
    assert (before.position, before.velocity, before.acceleration) == (0.0, 0.0, 0.0)
    d = 1e-5
    for t in np.linspace(0.01, 0.99, 50):
        lo, mid, hi = ref.sample(t - d), ref.sample(t), ref.sample(t + d)
        assert (hi.position - lo.position) / (2 * d) == pytest.approx(mid.velocity, abs=1e-8)
        assert (hi.velocity - lo.velocity) / (2 * d) == pytest.approx(mid.acceleration, abs=1e-6)
    after = ref.sample(2.0)
    assert after.position == ref.sample(1.0).position and after.velocity == 0.0


def test_exactly_one_of_cycles_and_duration() -> None:
    with pytest.raises(ConfigError):
        SineReference(0.01, 0.1)
    with pytest.raises(ConfigError):
        SineReference(0.01, 0.1, cycles=1, duration=1.0)
    with pytest.raises(ConfigError) as info:
        SineReference(-0.01, 0.1, cycles=1)
    assert info.value.key == "amplitude"
