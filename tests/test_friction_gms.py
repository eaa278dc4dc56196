"""Generalized Maxwell-slip friction against the analytic elasto-plastic element solutions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from friction import GMSElementParams, GMSFriction, StribeckCurve, StribeckParams

# 002 Table 5.1 (curve) and Table 6.1 (elements)
POS = StribeckParams(coulomb=33.0, static=43.0, viscous=150.0, stribeck_velocity=0.0025, shape=0.7)
NEG = StribeckParams(coulomb=32.3, static=42.0, viscous=140.0, stribeck_velocity=0.003, shape=0.8)
CURVE = StribeckCurve(POS, NEG)
K = [1.1e7, 9.1e5, 2.0e5, 5.0e4]
W = [14.65, 9.28, 11.03, 4.19]
ALPHA = [w / sum(W) for w in W]
C = 1.0e4


def hapticmaster(presliding_damping: float = 0.0) -> GMSFriction:
    return GMSFriction.from_saturation_forces(CURVE, K, W, C, presliding_damping)


def move(model: GMSFriction, dx: float, speed: float, steps: int) -> float:
    """Travel dx [m] at |v| = speed in ``steps`` equal steps; return the last force."""
    v = math.copysign(speed, dx)
    dt = abs(dx) / speed / steps
    force = 0.0
    for _ in range(steps):
        force = model.step(v, dt)
    return force


class ElastoPlastic:
    """Reference: the exact solution of a Maxwell-slip element at constant |v| (g fixed per
    direction), written as a play/stop operator: F_i <- clip(F_i + k_i dx, -alpha_i g-, alpha_i g+)
    applied to monotone pieces of the displacement."""

    def __init__(self, k: list[float], alpha: list[float], g_pos: float, g_neg: float) -> None:
        self.k = np.array(k)
        self.hi = np.array(alpha) * g_pos
        self.lo = -np.array(alpha) * g_neg
        self.f = np.zeros(len(k))

    def move(self, dx: float) -> float:
        if dx > 0:
            self.f = np.minimum(self.f + self.k * dx, np.maximum(self.hi, self.f))
        else:
            self.f = np.maximum(self.f + self.k * dx, np.minimum(self.lo, self.f))
        return float(self.f.sum())


# ------------------------------------------------------------------------------- presliding


def test_stick_from_virgin_state_is_a_spring_sum() -> None:
    model = hapticmaster()
    k_total = sum(K)
    assert model.total_stiffness == pytest.approx(k_total, rel=1e-15)
    v, dt = 1e-4, 1e-4
    x_first_slip = min(a * CURVE.g(v) / k for a, k in zip(ALPHA, K, strict=True))
    x = 0.0
    while x + v * dt < x_first_slip:
        force = model.step(v, dt)
        x += v * dt
        assert force == pytest.approx(k_total * x + CURVE.viscous(v), rel=1e-12)
    assert model.state()[4:] == (0.0, 0.0, 0.0, 0.0)  # all sticking


def test_presliding_damping_is_sigma1_v_in_stick_and_vanishes_in_slip() -> None:
    sigma1 = 2500.0
    model = hapticmaster(sigma1)
    v = 1e-4
    force = model.step(v, 5e-3)  # x = 0.5 um: still all sticking
    assert force == pytest.approx(sum(K) * v * 5e-3 + sigma1 * v + CURVE.viscous(v), rel=1e-12)
    force = move(model, 1e-3, v, 100)  # far into sliding
    assert force == pytest.approx(CURVE.steady_state(v), rel=1e-12)


@pytest.mark.parametrize("v", [2e-4, -2e-4, 1e-3, -3e-3])
def test_virgin_curve_is_sum_of_clipped_springs(v: float) -> None:
    model = hapticmaster()
    g = CURVE.g(v)
    steps = 400
    dt = 2e-4 / abs(v) / steps
    for n in range(1, steps + 1):
        force = model.step(v, dt)
        x = abs(v) * dt * n
        expected = math.copysign(
            sum(min(k * x, a * g) for k, a in zip(K, ALPHA, strict=True)), v
        ) + CURVE.viscous(v)
        assert force == pytest.approx(expected, rel=1e-10, abs=1e-9)


@pytest.mark.parametrize("v", [1e-5, 0.001, 0.0025, 0.02, 0.3, -1e-5, -0.003, -0.04, -0.3])
def test_constant_velocity_settles_on_the_stribeck_curve(v: float) -> None:
    model = hapticmaster()
    move(model, math.copysign(3e-4, v), abs(v), 50)  # past the presliding range
    force = model.step(v, 1e-3)
    assert force == pytest.approx(CURVE.steady_state(v), rel=1e-12)
    assert model.state()[4:] == (1.0, 1.0, 1.0, 1.0)


def test_slip_attraction_is_exponential_with_rate_c_over_g() -> None:
    model = hapticmaster()
    v1, v2 = 0.001, 0.02  # same direction, g drops from g1 to g2
    move(model, 3e-4, v1, 30)
    g1, g2 = CURVE.g(v1), CURVE.g(v2)
    for n in range(1, 30):
        force = model.step(v2, 2e-4)
        t = 2e-4 * n
        hyst = g2 + (g1 - g2) * math.exp(-C * t / g2)
        assert force == pytest.approx(hyst + CURVE.viscous(v2), rel=1e-12)


# -------------------------------------------------------------------------------- hysteresis


def test_cycle_below_break_away_is_a_closed_loop() -> None:
    speed = 1e-3
    g_pos, g_neg = CURVE.g(speed), CURVE.g(-speed)
    model = hapticmaster()
    ref = ElastoPlastic(K, ALPHA, g_pos, g_neg)
    a = 3e-5  # elements 1 and 2 slip, 3 and 4 stay elastic: below break-away
    g_min = min(g_pos, g_neg)
    assert K[1] * a > ALPHA[1] * max(g_pos, g_neg) and K[2] * a < ALPHA[2] * g_min
    path = [a] + [-2 * a, 2 * a] * 3
    tips: list[float] = []
    for dx in path:
        # compare inside each leg, every 1/20 of it
        for _ in range(20):
            force = move(model, dx / 20, speed, 3)
            expected = ref.move(dx / 20) + CURVE.viscous(math.copysign(speed, dx))
            assert force == pytest.approx(expected, rel=1e-10, abs=1e-9)
        tips.append(force - CURVE.viscous(math.copysign(speed, dx)))
    # the tip forces: slipping elements at +-alpha g, elastic ones at +-k a
    f_top = (ALPHA[0] + ALPHA[1]) * g_pos + (K[2] + K[3]) * a
    f_bottom = -(ALPHA[0] + ALPHA[1]) * g_neg - (K[2] + K[3]) * a
    assert tips[0] == pytest.approx(f_top, rel=1e-10)
    for i in range(1, len(tips)):
        assert tips[i] == pytest.approx(f_bottom if i % 2 else f_top, rel=1e-10)
    assert max(tips) < g_pos  # never broke away
    # the loop closes: the second and third ascending legs are identical
    assert tips[4] == pytest.approx(tips[2], rel=1e-13)
    assert tips[6] == pytest.approx(tips[4], rel=1e-13)


def test_inner_loop_closes_onto_the_outer_curve() -> None:
    speed = 2e-4
    outer = hapticmaster()
    inner = hapticmaster()
    big = 7e-5  # element 3 slips as well, element 4 stays elastic
    for m in (outer, inner):
        move(m, big, speed, 70)
        move(m, -big, speed, 70)  # now on the descending outer branch at x = 0
    # 'inner' makes an inner loop: up 2e-5 and back down to x = 0
    f_before = inner.step(0.0, 0.0)
    f_up = move(inner, 2e-5, speed, 20)
    assert f_up > f_before
    f_back = move(inner, -2e-5, speed, 20)
    assert f_back - CURVE.viscous(-speed) == pytest.approx(f_before, rel=1e-12)
    # continuing down, both follow the same outer branch (non-local memory)
    g_pos, g_neg = CURVE.g(speed), CURVE.g(-speed)
    ref = ElastoPlastic(K, ALPHA, g_pos, g_neg)
    ref.move(big)
    ref.move(-big)
    for _ in range(10):
        f_outer = move(outer, -1e-5, speed, 10)
        f_inner = move(inner, -1e-5, speed, 10)
        f_ref = ref.move(-1e-5) + CURVE.viscous(-speed)
        assert f_inner == pytest.approx(f_outer, rel=1e-11)
        assert f_outer == pytest.approx(f_ref, rel=1e-10, abs=1e-9)
    assert np.allclose(inner.state(), outer.state(), rtol=1e-11, atol=1e-9)


def test_one_big_step_equals_many_small_steps() -> None:
    profile = [
        (1e-4, 2e-3),  # stick, then element 1 switches inside the step
        (0.003, 0.05),  # everything slips, |v| grows: g falls, exponential attraction
        (0.0005, 0.01),  # |v| falls: elements exceed nothing, attracted upwards
        (-0.0002, 0.4),  # reversal, presliding, break-away inside the step
        (0.0, 0.1),
        (-0.01, 0.02),
        (2e-5, 3.0),
    ]
    for sigma1 in (0.0, 3000.0):
        coarse = hapticmaster(sigma1)
        fine = hapticmaster(sigma1)
        for v, duration in profile:
            f_coarse = coarse.step(v, duration)
            f_fine = move(fine, v * duration, abs(v), 2000) if v else fine.step(0.0, duration)
            assert f_coarse == pytest.approx(f_fine, rel=1e-9, abs=1e-9)
            assert np.allclose(coarse.state(), fine.state(), rtol=1e-9, atol=1e-9)


def test_state_reset_and_rest() -> None:
    model = hapticmaster()
    move(model, 5e-6, 1e-4, 5)
    forces = model.state()[:4]
    assert model.step(0.0, 1.0) == pytest.approx(sum(forces), rel=1e-15)
    assert len(model.state()) == 8
    model.reset()
    assert model.state() == (0.0,) * 4 + (0.0,) * 4


# ---------------------------------------------------------------------------- directional

K_NEG = [6.0e6, 1.2e6, 1.5e5, 3.0e4]
W_NEG = [12.0, 8.0, 13.0, 6.0]
ALPHA_NEG = [w / sum(W_NEG) for w in W_NEG]


def directional() -> GMSFriction:
    return GMSFriction.from_saturation_forces(
        CURVE, K, W, C, negative_stiffnesses=K_NEG, negative_saturation_forces=W_NEG
    )


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_directional_virgin_curve_uses_the_set_of_the_motion_direction(sign: float) -> None:
    k, alpha = (K, ALPHA) if sign > 0 else (K_NEG, ALPHA_NEG)
    model = directional()
    v = sign * 5e-4
    g = CURVE.g(v)
    for n in range(1, 101):
        force = model.step(v, 2e-4 / abs(v) / 100)
        x = 2e-4 * n / 100
        expected = sign * sum(min(ki * x, ai * g) for ki, ai in zip(k, alpha, strict=True))
        assert force - CURVE.viscous(v) == pytest.approx(expected, rel=1e-10, abs=1e-9)
    assert model.step(v, 1.0) == pytest.approx(CURVE.steady_state(v), rel=1e-12)


def test_directional_branch_after_full_negative_slip_is_bilinear() -> None:
    model = directional()
    speed = 5e-4
    move(model, -3e-4, speed, 30)  # full negative slip: F_i = -alpha_i^- g-
    g_neg, g_pos = CURVE.g(-speed), CURVE.g(speed)
    start = [-a * g_neg for a in ALPHA_NEG]
    for n in range(1, 201):
        force = model.step(speed, 4e-4 / speed / 200)
        y = 4e-4 * n / 200
        expected = 0.0
        for f0, kp, kn, ap in zip(start, K, K_NEG, ALPHA, strict=True):
            y0 = -f0 / kn  # relax the negative side with k^-
            fi = f0 + kn * y if y < y0 else min(kp * (y - y0), ap * g_pos)
            expected += fi
        assert force - CURVE.viscous(speed) == pytest.approx(expected, rel=1e-10, abs=1e-9)


def test_directional_dither_in_stick_does_not_ratchet() -> None:
    model = directional()
    move(model, 1e-5, 1e-4, 10)  # element 1 slipping, the others loaded positive
    move(model, -2e-6, 1e-4, 4)  # the stiff element now carries negative force
    reference = model.step(0.0, 0.0)
    for _ in range(50):
        move(model, 5e-7, 1e-4, 3)
        move(model, -5e-7, 1e-4, 3)
    assert model.step(0.0, 0.0) == pytest.approx(reference, rel=1e-10)


def test_directional_with_identical_sets_is_plain_gms() -> None:
    same = GMSFriction.from_saturation_forces(
        CURVE, K, W, C, 1000.0, negative_stiffnesses=K, negative_saturation_forces=W
    )
    plain = hapticmaster(1000.0)
    assert same.negative == plain.negative == plain.elements  # one set: the same for both
    rng = np.random.default_rng(7)
    for _ in range(400):
        v = float(rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-5, -1))
        dt = float(rng.uniform(1e-5, 1e-3))
        assert same.step(v, dt) == plain.step(v, dt)  # no split at F_i = 0: the same numbers
        assert same.state() == plain.state()


def test_directional_one_big_step_equals_many_small_steps() -> None:
    coarse, fine = directional(), directional()
    for v, duration in [(-3e-4, 1.0), (2e-4, 0.5), (0.004, 0.05), (-1e-4, 0.3)]:
        f_coarse = coarse.step(v, duration)
        f_fine = move(fine, v * duration, abs(v), 1500)
        assert f_coarse == pytest.approx(f_fine, rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "factory, name",
    [
        (lambda: GMSElementParams(0.0, 0.5), "stiffness"),
        (lambda: GMSElementParams(1e5, -0.5), "fraction"),
        (lambda: GMSFriction(CURVE, [], C), "at least one element"),
        (lambda: GMSFriction(CURVE, [GMSElementParams(1e5, 0.6)], C), "sum to 1"),
        (lambda: GMSFriction(CURVE, [GMSElementParams(1e5, 1.0)], 0.0), "attraction"),
        (
            lambda: GMSFriction(CURVE, [GMSElementParams(1e5, 1.0)], C, -1.0),
            "presliding_damping",
        ),
        (lambda: GMSFriction.from_saturation_forces(CURVE, K, W[:3], C), "same length"),
        (lambda: GMSFriction.from_saturation_forces(CURVE, K, [1, 2, 0, 3], C), "saturation"),
        (
            lambda: GMSFriction(
                StribeckCurve(POS, StribeckParams(0.0, 0.0, 1.0, 0.01)),
                [GMSElementParams(1e5, 1.0)],
                C,
            ),
            "curve.negative",
        ),
        (
            lambda: GMSFriction.from_saturation_forces(
                CURVE, K, W, C, negative_stiffnesses=K[:2], negative_saturation_forces=W[:2]
            ),
            "same number",
        ),
        (
            lambda: GMSFriction(
                CURVE, [GMSElementParams(1e5, 1.0)], C, negative=[GMSElementParams(1e5, 0.9)]
            ),
            "negative",
        ),
        (
            lambda: GMSFriction.from_saturation_forces(CURVE, K, W, C, negative_stiffnesses=K),
            "both negative_stiffnesses and negative_saturation_forces",
        ),
    ],
)
def test_invalid_parameters_raise_value_error_naming_them(factory: object, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        factory()  # type: ignore[operator]


def test_fractions_within_tolerance_are_accepted() -> None:
    model = GMSFriction(CURVE, [GMSElementParams(1e5, 0.5), GMSElementParams(2e5, 0.5 + 5e-7)], C)
    assert model.total_stiffness == pytest.approx(3e5)
