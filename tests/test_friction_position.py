"""Position-dependent friction scale: determinism, spread over the stroke, trend, bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from friction import FrictionProfile
from friction.position import HAPTICMASTER_SPREAD, HAPTICMASTER_STROKE, MIN_SCALE

FS = 43.0  # 002: Fs (positive direction)
STROKE = np.linspace(HAPTICMASTER_STROKE[0], HAPTICMASTER_STROKE[1], 20001)


def sample(profile: FrictionProfile, x: np.ndarray = STROKE) -> np.ndarray:
    return np.array([profile.scale(float(xi)) for xi in x])


def test_same_seed_same_profile_and_different_seeds_differ() -> None:
    a = sample(FrictionProfile(seed=11))
    b = sample(FrictionProfile(seed=11))
    c = sample(FrictionProfile(seed=12))
    assert np.array_equal(a, b)
    assert np.max(np.abs(a - c)) > 0.05 * HAPTICMASTER_SPREAD


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 99])
def test_break_away_spread_over_the_stroke_is_the_requested_one(seed: int) -> None:
    # 002: break-away forces 35-45 N around Fs = 43 N, irregular with position
    profile = FrictionProfile(spread=10.0 / FS, trend=0.0, trend_quadratic=0.0, seed=seed)
    breakaway = FS * sample(profile)
    span = float(breakaway.max() - breakaway.min())
    assert 0.97 * 10.0 <= span <= 10.0 * (1 + 1e-3)
    assert float(np.mean(breakaway)) == pytest.approx(FS, abs=0.02 * 10.0)  # zero-mean part
    # the variation is irregular, not one slow wave: it changes sign many times
    crossings = np.count_nonzero(np.diff(np.sign(breakaway - FS)))
    assert crossings >= 2 * 0.25 / 0.05  # at least the longest wavelength's count


def test_wavelengths_stay_in_their_band() -> None:
    profile = FrictionProfile(trend=0.0, trend_quadratic=0.0, seed=5, modes=24)
    length = 2.0  # [m], Hann window, frequency bins of 1 / length
    x = np.linspace(-1.0, 1.0, 2**17, endpoint=False)
    values = np.array([profile.irregular_exact(float(xi)) for xi in x])
    spectrum = np.abs(np.fft.rfft((values - values.mean()) * np.hanning(x.size)))
    freq = np.fft.rfftfreq(x.size, d=x[1] - x[0])  # [1/m]
    strong = freq[spectrum > 0.05 * spectrum.max()]
    tol = 2.0 / length  # the main lobe of the window
    assert strong.min() >= 1.0 / profile.longest_wavelength - tol
    assert strong.max() <= 1.0 / profile.shortest_wavelength + tol


def test_table_matches_the_series() -> None:
    profile = FrictionProfile(seed=8)
    x = np.linspace(-0.3, 0.35, 50001)  # inside and outside the table
    table = np.array([profile.irregular(float(xi)) for xi in x])
    series = np.array([profile.irregular_exact(float(xi)) for xi in x])
    assert np.max(np.abs(table - series)) < 1e-5 * profile.spread


def test_trend_has_the_requested_amplitude_and_stays_flat_beyond_the_stroke() -> None:
    trend, quad = 0.08, 0.06
    profile = FrictionProfile(spread=0.0, trend=trend, trend_quadratic=quad, modes=0)
    lo, hi = HAPTICMASTER_STROKE
    centre = 0.5 * (lo + hi)
    assert profile.scale(hi) - profile.scale(lo) == pytest.approx(trend, rel=1e-13)
    assert profile.scale(hi) == pytest.approx(1.0 + trend / 2 + quad * 2.0 / 3.0, rel=1e-14)
    assert profile.scale(centre) == pytest.approx(1.0 - quad / 3.0, rel=1e-14)
    ends = 0.5 * (profile.scale(hi) + profile.scale(lo))
    assert ends - profile.scale(centre) == pytest.approx(quad, rel=1e-12)
    assert float(np.mean(sample(profile))) == pytest.approx(1.0, abs=1e-4)
    assert profile.scale(hi + 1.0) == profile.scale(hi)
    assert profile.scale(lo - 1.0) == profile.scale(lo)
    assert profile.trend_part(hi) == pytest.approx(profile.scale(hi) - 1.0, rel=1e-14)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"seed": 2},
        {"seed": 3, "trend": 0.1, "trend_quadratic": -0.2},
        {"seed": 4, "trend": -0.3, "trend_quadratic": 0.1, "spread": 0.4},
        {"spread": 0.0, "trend": 0.02, "trend_quadratic": -0.3, "modes": 0},
    ],
)
def test_max_scale_bounds_the_profile_everywhere(kwargs: dict[str, float]) -> None:
    profile = FrictionProfile(**kwargs)  # type: ignore[arg-type]
    s = sample(profile, np.linspace(-3.0, 3.0, 120001))
    assert s.max() <= profile.max_scale
    assert profile.max_scale < 1.0 + 3.0 * profile.spread + abs(profile.trend) + 0.3
    if profile.spread == 0.0:  # the trend's maximum is attained
        assert s.max() == pytest.approx(profile.max_scale, rel=1e-8)


def test_scale_never_falls_below_half() -> None:
    profile = FrictionProfile(spread=0.99, trend=-0.9, trend_quadratic=-0.49, seed=4)
    s = sample(profile, np.linspace(-1.0, 1.0, 40001))
    assert s.min() >= MIN_SCALE
    assert np.any(s == MIN_SCALE)  # the bound is active for this extreme choice


def test_uniform_is_one_everywhere() -> None:
    profile = FrictionProfile.uniform()
    assert profile.is_uniform
    assert all(profile.scale(x) == 1.0 for x in (-10.0, -0.1, 0.0, 0.05, 3.0))
    assert profile.max_scale == 1.0
    assert profile(0.01) == 1.0


def test_default_profile_is_within_002_band() -> None:
    profile = FrictionProfile(seed=0)
    s = sample(profile)
    # irregular span 10 N at Fs = 43 N, widened or narrowed by at most the trend's own span
    assert math.isclose(profile.spread, HAPTICMASTER_SPREAD)
    trend_span = FS * (abs(profile.trend) + abs(profile.trend_quadratic))
    span = FS * float(s.max() - s.min())
    assert 10.0 - trend_span <= span <= 10.0 * (1 + 1e-3) + trend_span


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"spread": -0.1}, "spread"),
        ({"spread": 1.0}, "spread"),
        ({"trend": 1.0}, "trend"),
        ({"trend_quadratic": -0.7}, "trend_quadratic"),
        ({"stroke": (0.1, -0.1)}, "stroke"),
        ({"shortest_wavelength": 0.0}, "shortest_wavelength"),
        ({"shortest_wavelength": 0.1, "longest_wavelength": 0.05}, "wavelength"),
        ({"seed": 1.5}, "seed"),
        ({"modes": 0}, "modes"),
    ],
)
def test_invalid_parameters_raise_value_error_naming_them(
    kwargs: dict[str, object], name: str
) -> None:
    with pytest.raises(ValueError, match=name):
        FrictionProfile(**kwargs)  # type: ignore[arg-type]
