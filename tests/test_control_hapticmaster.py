"""002's lead + integral controller: frequency response, gains, units and a closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import dfreqresp, dlsim

from hil.control import (
    DOCUMENT_K,
    DOCUMENT_KA,
    HAPTICMASTER_K,
    HAPTICMASTER_MASS,
    HapticMasterController,
)
from kernel.errors import ConfigError, ModelError

H = 1.0 / 2500.0  # 002's loop rate
K = HAPTICMASTER_K
F_ZERO, F_POLE, F_INT = 8.0, 500.0, 5.0  # 002 Table 4.1


def ctrl(integral: bool = True, **kwargs: float) -> HapticMasterController:
    return HapticMasterController(K, F_ZERO, F_POLE, F_INT, h=H, integral=integral, **kwargs)


def analytic(f: np.ndarray, integral: bool) -> np.ndarray:
    s = 2j * np.pi * f
    c = K * (s / (2 * np.pi * F_ZERO) + 1) / (s / (2 * np.pi * F_POLE) + 1)
    return c * (s + 2 * np.pi * F_INT) / s if integral else c


@pytest.mark.parametrize("prewarp", [None, 45.0])
@pytest.mark.parametrize("integral", [True, False])
def test_discrete_response_matches_c_of_j_omega_up_to_100_hz(
    integral: bool, prewarp: float | None
) -> None:
    c = HapticMasterController(K, h=H, integral=integral, prewarp_hz=prewarp)
    f = np.linspace(0.5, 100.0, 400)
    b, a = c.discrete_tf()
    _, resp = dfreqresp((b, a, H), w=2 * np.pi * f * H)
    np.testing.assert_allclose(resp, c.frequency_response(f), rtol=1e-9)
    expected = analytic(f, integral)
    np.testing.assert_allclose(c.continuous_response(f), expected, rtol=1e-12)
    assert np.max(np.abs(np.abs(resp) / np.abs(expected) - 1.0)) < 0.01
    assert np.max(np.abs(np.degrees(np.angle(resp / expected)))) < 1.0


@pytest.mark.parametrize("integral", [True, False])
def test_stepping_is_the_discrete_transfer_function(integral: bool) -> None:
    c = ctrl(integral)
    u = np.random.default_rng(3).normal(0.0, 1e-4, 1500)
    b, a = c.discrete_tf()
    (y_ref,) = dlsim((b, a, H), u)[1].T
    y = np.array([c.step(float(e)) for e in u])
    np.testing.assert_allclose(y, y_ref, rtol=1e-8, atol=1e-8 * np.max(np.abs(y_ref)))


def test_static_and_high_frequency_gains_are_the_analytic_ones() -> None:
    pd = ctrl(integral=False)
    b, a = pd.discrete_tf()
    assert sum(b) / sum(a) == pytest.approx(K, rel=1e-12)  # z = 1 <-> s = 0
    alt = [(-1.0) ** i for i in range(len(a))]
    nyquist = np.dot(alt, b) / np.dot(alt, a)  # z = -1 <-> s = infinity (Tustin)
    assert nyquist == pytest.approx(K * F_POLE / F_ZERO, rel=1e-12)
    assert pd.static_gain == K
    assert pd.high_frequency_gain == pytest.approx(K * F_POLE / F_ZERO, rel=1e-15)

    pid = ctrl(integral=True)
    b, a = pid.discrete_tf()
    alt = [(-1.0) ** i for i in range(len(a))]
    assert np.dot(alt, b) / np.dot(alt, a) == pytest.approx(K * F_POLE / F_ZERO, rel=1e-12)
    assert sum(a) == pytest.approx(0.0, abs=1e-15)  # a pole at z = 1: infinite static gain
    assert pid.static_gain == math.inf
    # near z = 1, C(z) ~ k w_i h / (z - 1): the residue b(1) / (d/dz sum a_i z^-i at z = 1)
    residue = sum(b) / -sum(i * ai for i, ai in enumerate(a))
    assert residue == pytest.approx(K * 2 * math.pi * F_INT * H, rel=1e-9)


def test_k_in_n_per_m_gives_002s_45_hz_bandwidth_on_the_22_kg_mass() -> None:
    k_si = HAPTICMASTER_K
    assert k_si == pytest.approx(DOCUMENT_K * HAPTICMASTER_MASS / DOCUMENT_KA)
    assert k_si == pytest.approx(3.14e5, rel=1e-3)
    c = ctrl()
    f = np.linspace(10.0, 200.0, 19001)
    loop = c.continuous_response(f) / (HAPTICMASTER_MASS * (2j * np.pi * f) ** 2)
    i = int(np.argmin(np.abs(np.abs(loop) - 1.0)))
    assert 40.0 < f[i] < 50.0  # 002: bandwidth ~45 Hz
    assert 180.0 + np.degrees(np.angle(loop[i])) > 30.0  # 002: phase margin > 30 deg


def closed_loop(c: HapticMasterController, disturbance: float, steps: int) -> np.ndarray:
    """x_ref = 0, exact ZOH double integrator m x'' = u + d; returns the error history."""
    m = HAPTICMASTER_MASS
    x = v = 0.0
    errors = np.empty(steps)
    for k in range(steps):
        e = -x
        errors[k] = e
        force = c.step(e) + disturbance
        x += v * H + 0.5 * H * H * force / m
        v += H * force / m
    return errors


def test_integral_action_removes_a_constant_disturbance_error() -> None:
    d = 40.0  # N, about 002's Coulomb level
    steps = int(3.0 / H)
    pd_error = closed_loop(ctrl(integral=False), d, steps)
    assert pd_error[-1] == pytest.approx(-d / K, rel=1e-3)  # PD: e = -d / C(0)
    pid_error = closed_loop(ctrl(integral=True), d, steps)
    assert abs(pid_error[-1]) < 1e-4 * d / K
    assert np.max(np.abs(pid_error)) < 2.0 * d / K  # and it is well damped on the way


def test_integral_limit_clamps_the_integral_term() -> None:
    c = ctrl(integral_limit=10.0)
    for _ in range(2500):
        c.step(1e-3)
    assert c.integral_term == 10.0
    c.reset()
    assert c.integral_term == 0.0
    assert c.state() == (0.0, 0.0)


def test_velocity_error_is_refused() -> None:
    with pytest.raises(ModelError):
        ctrl().step(0.0, 0.0)


@pytest.mark.parametrize(
    "kwargs, key",
    [({"k": -1.0}, "k"), ({"f_pole": 1250.0}, "f_pole"), ({"f_zero": 0.0}, "f_zero")],
)
def test_bad_parameters(kwargs: dict[str, float], key: str) -> None:
    args = {"k": K, "f_zero": F_ZERO, "f_pole": F_POLE, "f_int": F_INT} | kwargs
    with pytest.raises(ConfigError) as info:
        HapticMasterController(args["k"], args["f_zero"], args["f_pole"], args["f_int"], h=H)
    assert info.value.key == key
    assert "HapticMasterController" in str(info.value)


@pytest.mark.parametrize("integral", [True, False])
@pytest.mark.parametrize("f", [1.0, 10.0, 45.0, 100.0])
def test_tacho_derivative_gives_the_same_c_of_j_omega(integral: bool, f: float) -> None:
    """002 4.1: the derivative from the tacho. With the exact velocity error e' the steady
    sinusoidal response to e = sin(w t) is C(jw), as with the lead on e itself."""
    c = HapticMasterController(K, h=H, integral=integral, derivative="tacho")
    assert c.uses_velocity_error
    w = 2 * np.pi * f
    t = np.arange(round(12.0 / H)) * H  # 12 s: the 5 Hz integral corner has settled
    e = 1e-5 * np.sin(w * t)
    de = 1e-5 * w * np.cos(w * t)
    y = np.array([c.step(float(a), float(b)) for a, b in zip(e, de, strict=True)])
    tail = t >= t[-1] - 2.0  # the last 2 s: whole periods of every f here
    basis = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])
    (sin_part, cos_part), *_ = np.linalg.lstsq(basis, y[tail], rcond=None)
    measured = (sin_part + 1j * cos_part) / 1e-5
    expected = analytic(np.array([f]), integral)[0]
    assert abs(measured / expected - 1.0) < 0.02
    with pytest.raises(ModelError, match="needs the velocity error"):
        c.step(0.0)
    with pytest.raises(ModelError, match="two inputs"):
        c.discrete_tf()
    with pytest.raises(ModelError, match="derivative"):
        HapticMasterController(K, h=H, derivative="encoder")
