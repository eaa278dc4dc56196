"""DiscreteLTI: Tustin coefficients, stepping against scipy's dlsim, prewarping, gains, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete, dlsim

from hil.control import DiscreteLTI, tustin_sample_time
from kernel.errors import ConfigError

H = 1.0 / 2000.0
# a lightly damped second-order low-pass with a zero: 3 (s/50 + 1) w^2 / (s^2 + 2 z w s + w^2)
W = 2.0 * math.pi * 80.0
NUM = [3.0 * W * W / 50.0, 3.0 * W * W]
DEN = [1.0, 2.0 * 0.2 * W, W * W]


def test_coefficients_are_scipy_bilinear() -> None:
    lti = DiscreteLTI(NUM, DEN, H)
    bz, az, _ = cont2discrete((NUM, DEN), H, method="bilinear")
    np.testing.assert_allclose(lti.b, np.ravel(bz) / az[0], rtol=1e-12)
    np.testing.assert_allclose(lti.a, np.ravel(az) / az[0], rtol=1e-12)
    assert lti.a[0] == 1.0
    assert lti.order == 2


@pytest.mark.parametrize(
    ("num", "den", "prewarp_hz"),
    [
        ([5.0], [1.0, 3.0], None),  # a first-order low-pass, no zero
        ([2.0, 0.0, 7.0], [0.01, 1.0, 40.0, 900.0], 120.0),  # third order, prewarped
        ([1.0, 2.0, 3.0, 4.0], [4.0, 3.0, 2.0, 1.0], None),  # biproper
    ],
)
def test_the_bilinear_substitution_is_scipys(
    num: list[float], den: list[float], prewarp_hz: float | None
) -> None:
    lti = DiscreteLTI(num, den, H, prewarp_hz=prewarp_hz)
    bz, az, _ = cont2discrete((num, den), tustin_sample_time(H, prewarp_hz), method="bilinear")
    b = np.concatenate([np.zeros(len(az) - np.ravel(bz).size), np.ravel(bz)])
    np.testing.assert_allclose(lti.b, b / az[0], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(lti.a, np.ravel(az) / az[0], rtol=1e-10, atol=1e-14)


def test_step_matches_dlsim_for_a_random_input() -> None:
    lti = DiscreteLTI(NUM, DEN, H)
    u = np.random.default_rng(1).normal(size=2000)
    (y_ref,) = dlsim((lti.b, lti.a, H), u)[1].T
    y = np.array([lti.step(float(v)) for v in u])
    np.testing.assert_allclose(y, y_ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(y_ref)))


def test_reset_restarts_from_zero_state() -> None:
    lti = DiscreteLTI(NUM, DEN, H)
    first = [lti.step(1.0) for _ in range(10)]
    assert any(s != 0.0 for s in lti.state())
    lti.reset()
    assert lti.state() == (0.0, 0.0)
    assert [lti.step(1.0) for _ in range(10)] == first


def test_static_and_nyquist_gains_are_the_continuous_ones() -> None:
    lti = DiscreteLTI(NUM, DEN, H)
    assert lti.dc_gain == pytest.approx(3.0, rel=1e-12)
    lead = DiscreteLTI([1.0 / 10.0, 1.0], [1.0 / 400.0, 1.0], H)  # (s/10 + 1)/(s/400 + 1)
    assert lead.nyquist_gain == pytest.approx(40.0, rel=1e-12)
    integrator = DiscreteLTI([1.0], [1.0, 0.0], H)
    assert integrator.dc_gain == math.inf


@pytest.mark.parametrize("f0", [10.0, 80.0, 400.0])
def test_prewarping_matches_the_continuous_response_at_the_prewarp_frequency(f0: float) -> None:
    lti = DiscreteLTI(NUM, DEN, H, prewarp_hz=f0)
    s = 2j * math.pi * f0
    expected = np.polyval(NUM, s) / np.polyval(DEN, s)
    got = complex(lti.frequency_response([f0])[0])
    assert abs(got - expected) <= 1e-9 * abs(expected)
    plain = complex(DiscreteLTI(NUM, DEN, H).frequency_response([f0])[0])
    assert abs(plain - expected) > abs(got - expected)
    assert tustin_sample_time(H, f0) > H


def test_static_gain_transfer_function_and_from_coefficients() -> None:
    gain = DiscreteLTI([2.5], [0.5], H)
    assert gain.order == 0
    assert gain.step(2.0) == 10.0
    fir = DiscreteLTI.from_coefficients([0.5, 0.5], [2.0], H)  # b = (0.25, 0.25), a = (1, 0)
    assert fir.a == (1.0, 0.0)
    assert [fir.step(1.0), fir.step(1.0), fir.step(0.0)] == [0.25, 0.5, 0.25]


@pytest.mark.parametrize(
    "num, den, h, prewarp, key",
    [
        ([1.0, 0.0, 0.0], [1.0, 1.0], H, None, "num"),
        ([1.0], [0.0], H, None, "den"),
        ([1.0], [1.0, 1.0], 0.0, None, "h"),
        ([1.0], [1.0, 1.0], H, 1000.0, "prewarp_hz"),
        ([math.nan], [1.0, 1.0], H, None, "num"),
    ],
)
def test_bad_parameters_are_config_errors(
    num: list[float], den: list[float], h: float, prewarp: float | None, key: str
) -> None:
    with pytest.raises(ConfigError) as info:
        DiscreteLTI(num, den, h, prewarp_hz=prewarp)
    assert info.value.key == key
    assert "\n" not in str(info.value)
