"""Sinc-shaped rolling friction (000) as a Masing hysteresis: eq. 5, eq. 6 / (A3), memory."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from friction import RollingFriction

A0 = 2.431 * 2.0 * math.pi / 12e-3  # 000: 2.431 N m at the screw, R = 12 mm / (2 pi) -> N
XS = 10e-6  # 000: presliding region 10 um
SPEED = 1e-4


def eq5(x: float) -> float:
    """000 eq. 5 (N2P): the friction after a reversal from -A0, x from the reversal point."""
    if x < 0.0:
        return -A0
    if x >= XS:
        return A0
    t = math.pi * math.sqrt(x / XS) - math.pi
    return 2.0 * A0 * math.sin(t) / t - A0


def full_swing(xi: float) -> float:
    """S(xi) = eq5(xi) + A0, the branch increment after any reversal."""
    return eq5(xi) + A0


def go(model: RollingFriction, dx: float, steps: int = 1, speed: float = SPEED) -> float:
    v = math.copysign(speed, dx)
    dt = abs(dx) / speed / steps
    force = 0.0
    for _ in range(steps):
        force = model.step(v, dt)
    return force


def saturated(sign: float) -> RollingFriction:
    model = RollingFriction(A0, XS)
    go(model, sign * 2.0 * XS, 20)
    assert model.state()[1] == sign * A0
    return model


def newton_sin_q_eq_mq(m: float) -> float:
    """000 Appendix: solve g(q) = M q - sin q = 0 on (0, pi) by Newton; g is convex there, so
    Newton from q = pi decreases monotonically to the root."""
    q = math.pi
    for _ in range(100):
        step = (m * q - math.sin(q)) / (m - math.cos(q))
        q -= step
        if abs(step) < 1e-15:
            break
    return q


def test_full_reversal_from_minus_a0_is_eq5() -> None:
    model = saturated(-1.0)
    xlin = model.linear_fraction * XS
    x = 0.0
    points = np.concatenate(([1e-4 * xlin, 0.5 * xlin], np.linspace(xlin, 1.3 * XS, 131)))
    for target in points:
        force = go(model, float(target) - x)
        x = float(target)
        if x < xlin:  # chord of S below xi_lin
            expected = -A0 + full_swing(xlin) * x / xlin
            assert force == pytest.approx(expected, rel=1e-12)
        else:
            assert force == pytest.approx(eq5(x), rel=1e-11, abs=1e-9 * A0)
    assert force == A0  # A0 after xs
    assert model.state()[3] == 0.0  # saturation wiped the memory
    # the finite stiffness right after a reversal is the chord slope
    assert model.max_stiffness == pytest.approx(full_swing(xlin) / xlin, rel=1e-14)


def test_eq5_values_at_intermediate_points() -> None:
    for frac in (0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.999):
        model = saturated(-1.0)
        force = go(model, frac * XS, 7)
        t = math.pi * math.sqrt(frac) - math.pi
        assert force == pytest.approx(2 * A0 * math.sin(t) / t - A0, rel=1e-11, abs=1e-9)
        # and the mirrored N2P -> P2N case
        model = saturated(1.0)
        assert go(model, -frac * XS, 7) == pytest.approx(-eq5(frac * XS), rel=1e-11, abs=1e-9)


@pytest.mark.parametrize("t_b_over_a0", [0.8, 0.3, -0.2, -0.7, -0.95])
def test_p2p_rebuilds_over_the_released_displacement(t_b_over_a0: float) -> None:
    t_b = t_b_over_a0 * A0
    m = (A0 - t_b) / (2.0 * A0)
    q = newton_sin_q_eq_mq(m)
    assert q == pytest.approx(brentq(lambda z: m * z - math.sin(z), 1e-9, math.pi), abs=1e-12)
    assert 0.0 < q < math.pi and math.sin(q) == pytest.approx(m * q, abs=1e-14)
    delta = XS * (1.0 - q / math.pi) ** 2  # |q| = pi - pi sqrt(delta / xs), (A2)
    # P2P: at +A0 in positive sliding, the torque falls to T_b while delta is released
    model = saturated(1.0)
    force = go(model, -delta, 5)
    assert force == pytest.approx(t_b, rel=1e-9, abs=1e-9 * A0)
    t = math.pi * math.sqrt(delta / XS) - math.pi
    assert -2 * A0 * math.sin(t) / t + A0 == pytest.approx(force, rel=1e-9, abs=1e-9 * A0)  # eq 6
    # re-acceleration: the force re-builds T_b + S(y) and reaches A0 after exactly delta
    y = 0.0
    for frac in (0.2, 0.5, 0.9, 0.999):
        force = go(model, frac * delta - y, 3)
        y = frac * delta
        assert force == pytest.approx(t_b + full_swing(y), rel=1e-10, abs=1e-9 * A0)
        assert force < A0
    assert go(model, 1.0005 * delta - y) == A0
    # N2N mirror: from -A0, release delta forwards -> -T_b, re-build over delta
    model = saturated(-1.0)
    assert go(model, delta, 5) == pytest.approx(-t_b, rel=1e-9, abs=1e-9 * A0)
    assert go(model, -0.999 * delta, 4) > -A0
    assert go(model, -0.002 * delta) == -A0


def test_virgin_curve_and_first_branch_rejoin_at_the_mirror_point() -> None:
    model = RollingFriction(A0, XS)
    x = 0.0
    for frac in (0.05, 0.1, 0.2, 0.3):
        force = go(model, frac * XS - x, 3)
        x = frac * XS
        assert force == pytest.approx(0.5 * full_swing(2 * x), rel=1e-11)
    f_tip = force
    force = go(model, -0.6 * XS, 11)  # back to -0.3 xs: the mirror point
    assert force == pytest.approx(-f_tip, rel=1e-9)
    force = go(model, -0.1 * XS, 5)  # continues on the virgin curve
    assert force == pytest.approx(-0.5 * full_swing(0.8 * XS), rel=1e-11)
    assert go(model, -0.2 * XS) == -A0  # the virgin curve saturates at xs / 2


def test_inner_loop_returns_to_the_outer_branch() -> None:
    model = saturated(-1.0)
    go(model, 0.6 * XS, 6)
    f_tip = model.state()[1]
    inner_low = go(model, -0.3 * XS, 3)
    assert inner_low == pytest.approx(f_tip - full_swing(0.3 * XS), rel=1e-11)
    assert model.state()[3] == 2.0
    back = go(model, 0.3 * XS, 3)
    assert back == pytest.approx(f_tip, rel=1e-10)
    # beyond the return point the outer branch continues (return-point memory)
    x = 0.6 * XS
    for target in (0.65 * XS, 0.8 * XS, 0.95 * XS):
        force = go(model, target - x)
        x = target
        assert force == pytest.approx(eq5(x), rel=1e-10)
    assert model.state()[3] == 1.0


@pytest.mark.parametrize("memory", [4, 6, 256])
def test_force_is_continuous_and_bounded_through_many_reversals(memory: int) -> None:
    model = RollingFriction(A0, XS, memory=memory)
    slope = model.max_stiffness
    rng = np.random.default_rng(3)
    force = 0.0
    amplitude = 1.5 * XS
    depth = 0.0
    sign = 1.0
    for k in range(400):  # a ringing that decays, then random dithering
        dx = sign * amplitude if k < 200 else float(rng.normal(0.0, 0.1 * XS))
        sign = -sign
        amplitude *= 0.97
        for _ in range(4):
            new = go(model, dx / 4)
            assert abs(new - force) <= slope * abs(dx / 4) * (1 + 1e-9) + 1e-9 * A0
            assert abs(new) <= A0
            force = new
        depth = max(depth, model.state()[3])
    assert depth <= memory
    if memory < 256:
        assert depth == memory  # the memory did overflow


def test_rate_independent_except_viscous() -> None:
    slow = RollingFriction(A0, XS, viscous=0.0)
    fast = RollingFriction(A0, XS, viscous=2.0e4)
    for dx in (3e-6, -7e-6, 2e-6, -1e-6, 4e-5):
        f_slow = go(slow, dx, 10, speed=1e-5)
        f_fast = go(fast, dx, 3, speed=0.2)
        assert f_fast - 2.0e4 * math.copysign(0.2, dx) == pytest.approx(f_slow, rel=1e-11)
    assert slow.step(0.0, 1.0) == slow.state()[1]
    slow.reset()
    assert slow.state() == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"amplitude": 0.0, "presliding_displacement": XS}, "amplitude"),
        ({"amplitude": A0, "presliding_displacement": -1.0}, "presliding_displacement"),
        ({"amplitude": A0, "presliding_displacement": XS, "viscous": -1.0}, "viscous"),
        ({"amplitude": A0, "presliding_displacement": XS, "linear_fraction": 0.0}, "linear"),
        ({"amplitude": A0, "presliding_displacement": XS, "memory": 2}, "memory"),
    ],
)
def test_invalid_parameters_raise_value_error_naming_them(
    kwargs: dict[str, float], name: str
) -> None:
    with pytest.raises(ValueError, match=name):
        RollingFriction(**kwargs)  # type: ignore[arg-type]
