"""PD and PID against scipy's dlsim of the same Tustin discretization and against lsim."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete, dlsim, lsim

from hil.control import PD, PID, FeedbackController
from kernel.errors import ConfigError

H = 1.0 / 2000.0  # the ball-screw stage's control cycle


def controllers(h: float, prewarp: float | None = None) -> list[FeedbackController]:
    return [
        PD(2.0e5, 1.5e3, 200.0, h=h, prewarp_hz=prewarp),
        PID(2.0e5, 3.0e6, 1.5e3, 200.0, h=h, prewarp_hz=prewarp),
    ]


def run(ctrl: FeedbackController, u: np.ndarray) -> np.ndarray:
    return np.array([ctrl.step(float(v)) for v in u])


@pytest.mark.parametrize("prewarp", [None, 50.0])
@pytest.mark.parametrize("index", [0, 1])
def test_matches_dlsim_of_the_tustin_discretization(index: int, prewarp: float | None) -> None:
    ctrl = controllers(H, prewarp)[index]
    num, den = ctrl.continuous_tf()
    bz, az, _ = cont2discrete(
        (num, den), ctrl.h if prewarp is None else _h_eff(prewarp), "bilinear"
    )
    np.testing.assert_allclose(ctrl.discrete_tf()[0], np.ravel(bz) / az[0], rtol=1e-10)
    u = np.concatenate([np.ones(200), np.random.default_rng(2).normal(0, 1e-3, 800)])
    (y_ref,) = dlsim((np.ravel(bz), az, H), u)[1].T
    y = run(ctrl, u)
    np.testing.assert_allclose(y, y_ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(y_ref)))


def _h_eff(f0: float) -> float:
    w0 = 2.0 * math.pi * f0
    return 2.0 * math.tan(w0 * H / 2.0) / w0


@pytest.mark.parametrize("index", [0, 1])
def test_step_response_matches_the_continuous_lsim_at_a_fine_sample_time(index: int) -> None:
    # Tustin is the trapezoidal rule with the input interpolated linearly between samples: the
    # sampled unit step (0 before t = 0, 1 from t = 0 on) is, for it, the continuous input
    # that ramps from 0 at t = -h to 1 at t = 0. lsim of that input is the continuous response.
    h = 1e-5
    ctrl = controllers(h)[index]
    n = 2000
    t = h * np.arange(n + 1)  # lsim's time, shifted by h: sample k of the controller is t[k + 1]
    u = np.ones(n + 1)
    u[0] = 0.0
    _, y_c, _ = lsim(ctrl.continuous_tf(), u, t)
    y = run(ctrl, u[1:])
    np.testing.assert_allclose(y, y_c[1:], rtol=0, atol=1e-4 * np.max(np.abs(y_c)))
    # and an ideal step at t = 0 differs only by that half-sample smear
    _, y_step, _ = lsim(ctrl.continuous_tf(), np.ones(n), t[:-1])
    assert np.max(np.abs(y - y_step)) < 1e-2 * np.max(np.abs(y_step))
    # (at the end only the integral keeps the half-sample offset, ki h / 2)
    assert abs(y[-1] - y_step[-1]) < 1e-4 * abs(y_step[-1])


def test_pd_static_gain_and_derivative_kick() -> None:
    pd = PD(1000.0, 10.0, 100.0, h=H)
    b, a = pd.discrete_tf()
    assert sum(b) / sum(a) == pytest.approx(1000.0, rel=1e-12)
    outputs = [pd.step(1.0) for _ in range(2000)]
    assert outputs[-1] == pytest.approx(1000.0, rel=1e-9)
    wf = 2 * math.pi * 100.0
    # the derivative kick: kp + kd w_f (2 / (2 + w_f h)), Tustin's b0 (kp + kd w_f continuous)
    assert outputs[0] == pytest.approx(1000.0 + 10.0 * wf * 2.0 / (2.0 + wf * H), rel=1e-12)


def test_velocity_error_path_equals_the_differentiating_path_for_a_smooth_error() -> None:
    t = np.arange(0.0, 0.5, H)
    w = 2.0 * math.pi * 3.0
    e = 1e-3 * np.sin(w * t)
    de = 1e-3 * w * np.cos(w * t)
    a = PID(2.0e5, 1.0e6, 1.5e3, 200.0, h=H)
    b = PID(2.0e5, 1.0e6, 1.5e3, 200.0, h=H)
    ya = np.array([a.step(float(x)) for x in e])
    yb = np.array([b.step(float(x), float(v)) for x, v in zip(e, de, strict=True)])
    late = t > 0.1  # after the start-up transient (de(0) != 0 while e(0) = 0)
    np.testing.assert_allclose(yb[late], ya[late], atol=2e-3 * np.max(np.abs(ya)))


def test_integral_is_clamped_and_unwinds_at_once() -> None:
    pid = PID(100.0, 1000.0, 0.0, 100.0, integral_limit=5.0, h=H)
    for _ in range(1000):  # 0.5 s at e = 1 m: unclamped the integral would reach 500 N
        pid.step(1.0)
    assert pid.integral == 5.0
    assert pid.step(1.0) == pytest.approx(100.0 + 5.0)
    # no windup to work off: the trapezoid (e_k + e_(k-1)) is 0 in the first step after the
    # sign change and the integral falls from the limit in the second
    pid.step(-1.0)
    assert pid.integral == 5.0
    pid.step(-1.0)
    assert pid.integral == pytest.approx(5.0 - 1000.0 * H, rel=1e-12)
    pid.reset()
    assert pid.integral == 0.0
    assert pid.state() == (0.0,)  # kd = 0: no derivative filter states


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"kp": 0.0}, "kp"),
        ({"kd": -1.0}, "kd"),
        ({"ki": -1.0}, "ki"),
        ({"derivative_filter_hz": 1000.0}, "derivative_filter_hz"),
        ({"integral_limit": 0.0}, "integral_limit"),
        ({"h": -1.0}, "h"),
        ({"kp": math.nan}, "kp"),
    ],
)
def test_bad_parameters_name_the_key_and_range(kwargs: dict[str, float], key: str) -> None:
    args: dict[str, float] = {
        "kp": 1.0,
        "ki": 1.0,
        "kd": 1.0,
        "derivative_filter_hz": 100.0,
        "integral_limit": 1.0,
        "h": H,
    }
    args.update(kwargs)
    with pytest.raises(ConfigError) as info:
        PID(**args)
    assert info.value.key == key
    assert str(info.value).startswith(f"PID: '{key}': a number in ")
