"""Stribeck curve, Dahl and LuGre models against analytic solutions and a stiff reference solver."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from friction import (
    DahlFriction,
    FrictionModel,
    LuGreFriction,
    StaticFriction,
    StribeckCurve,
    StribeckParams,
)

# 002 Table 5.1, + / - direction
POS = StribeckParams(coulomb=33.0, static=43.0, viscous=150.0, stribeck_velocity=0.0025, shape=0.7)
NEG = StribeckParams(coulomb=32.3, static=42.0, viscous=140.0, stribeck_velocity=0.003, shape=0.8)
CURVE = StribeckCurve(POS, NEG)


def run(model: FrictionModel, velocity: float, duration: float, steps: int) -> float:
    """Step ``model`` at constant velocity for ``duration`` in ``steps`` equal steps."""
    dt = duration / steps
    force = 0.0
    for _ in range(steps):
        force = model.step(velocity, dt)
    return force


# ------------------------------------------------------------------------------ Stribeck curve


def test_stribeck_at_zero_velocity_is_static_level() -> None:
    assert CURVE.g(0.0) == pytest.approx(POS.static, rel=1e-15)
    assert CURVE.g(-1e-12) == pytest.approx(NEG.static, rel=1e-6)
    assert CURVE.steady_state(0.0) == 0.0


@pytest.mark.parametrize("params, sign", [(POS, 1.0), (NEG, -1.0)])
def test_stribeck_at_stribeck_velocity(params: StribeckParams, sign: float) -> None:
    v = sign * params.stribeck_velocity
    expected_g = params.coulomb + (params.static - params.coulomb) / math.e
    assert CURVE.g(v) == pytest.approx(expected_g, rel=1e-13)
    assert CURVE.viscous(v) == pytest.approx(params.viscous * v, rel=1e-15)
    assert CURVE.steady_state(v) == pytest.approx(sign * expected_g + params.viscous * v, rel=1e-13)


@pytest.mark.parametrize("params, sign", [(POS, 1.0), (NEG, -1.0)])
def test_stribeck_at_large_velocity_is_coulomb_plus_viscous(
    params: StribeckParams, sign: float
) -> None:
    v = sign * 1.0  # 400 vs: the Stribeck term is exp(-(1/vs)^ds) < 1e-20
    assert CURVE.g(v) == pytest.approx(params.coulomb, rel=1e-12)
    assert CURVE.steady_state(v) == pytest.approx(
        sign * params.coulomb + params.viscous * v, rel=1e-12
    )
    # static model returns the same, independent of dt
    assert StaticFriction(CURVE).step(v, 1e-3) == CURVE.steady_state(v)


def test_stribeck_is_monotone_between_static_and_coulomb() -> None:
    v = np.geomspace(1e-6, 1.0, 200)
    for sign, p in ((1.0, POS), (-1.0, NEG)):
        g = np.array([CURVE.g(sign * x) for x in v])
        assert np.all(np.diff(g) <= 0.0)
        assert g[0] <= p.static and g[-1] >= p.coulomb


# ------------------------------------------------------------------------------------- Dahl


def dahl_rhs(
    fc: float, sigma0: float, i: float, v: float
) -> Callable[[float, np.ndarray], list[float]]:
    """Reference Dahl right-hand side dF/dt for a solver (with the base clamped at 0)."""

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        base = max(0.0, 1.0 - y[0] / fc * math.copysign(1.0, v)) if v != 0 else 0.0
        return [sigma0 * base**i * v]

    return rhs


def test_dahl_virgin_and_reversal_follow_the_exponential() -> None:
    fc, sigma0 = 33.0, 2.0e6
    model = DahlFriction(fc, sigma0)
    rng = np.random.default_rng(1)
    x = 0.0
    for _ in range(50):  # random step lengths, constant velocity
        dt = float(rng.uniform(1e-6, 1e-4))
        force = model.step(0.01, dt)
        x += 0.01 * dt
        assert force == pytest.approx(fc * (1.0 - math.exp(-sigma0 * x / fc)), rel=1e-12)
    f_r, x_r = force, x
    for _ in range(50):
        dt = float(rng.uniform(1e-6, 1e-4))
        force = model.step(-0.02, dt)
        x -= 0.02 * dt
        expected = -fc + (f_r + fc) * math.exp(-sigma0 * (x_r - x) / fc)
        assert force == pytest.approx(expected, rel=1e-11, abs=1e-12)


def test_dahl_exponent_two_closed_form() -> None:
    # i = 2 from rest: dF/dx = sigma0 (1 - F/Fc)^2  ->  F = Fc a x / (1 + a x), a = sigma0 / Fc
    fc, sigma0 = 10.0, 1.0e5
    model = DahlFriction(fc, sigma0, exponent=2.0)
    a = sigma0 / fc
    for k in range(1, 40):
        force = model.step(0.003, 1e-4)
        x = 0.003 * 1e-4 * k
        assert force == pytest.approx(fc * a * x / (1.0 + a * x), rel=1e-12)


@pytest.mark.parametrize("exponent", [0.5, 1.0, 2.0, 3.5])
def test_dahl_matches_solve_ivp(exponent: float) -> None:
    fc, sigma0 = 33.0, 1.0e6
    model = DahlFriction(fc, sigma0, exponent=exponent)
    segments = [(0.004, 5e-3), (-0.001, 6e-3), (0.0, 1e-3), (0.002, 2e-3), (-0.01, 3e-3)]
    f_ref = 0.0
    for v, duration in segments:
        steps = 7
        ts = np.linspace(0.0, duration, steps + 1)
        sol = solve_ivp(
            dahl_rhs(fc, sigma0, exponent, v),
            (0.0, duration),
            [f_ref],
            method="Radau",
            rtol=1e-10,
            atol=1e-10,
            t_eval=ts,
        )
        assert sol.success
        for k in range(steps):
            force = model.step(v, duration / steps)
            assert force == pytest.approx(sol.y[0][k + 1], rel=1e-6, abs=1e-7)
        f_ref = float(sol.y[0][-1])


@pytest.mark.parametrize("exponent", [0.5, 1.0, 2.0])
def test_dahl_one_big_step_equals_many_small_and_never_exceeds_fc(exponent: float) -> None:
    big = DahlFriction(20.0, 5e5, exponent)
    small = DahlFriction(20.0, 5e5, exponent)
    for v, duration in [(0.001, 2e-3), (-0.003, 1e-3), (0.5, 1.0), (-1e3, 1.0)]:
        f_big = big.step(v, duration)
        f_small = run(small, v, duration, 1000)
        assert f_big == pytest.approx(f_small, rel=1e-9, abs=1e-9)
        assert abs(f_big) <= 20.0
    assert big.state() == (f_big,)


def test_dahl_holds_at_rest_and_resets() -> None:
    model = DahlFriction(5.0, 1e4)
    force = model.step(0.01, 1e-3)
    assert model.step(0.0, 10.0) == force
    model.reset()
    assert model.state() == (0.0,)


# ------------------------------------------------------------------------------------ LuGre

SIGMA0 = 1.3e6  # 002 section 6.3
SIGMA1 = 4000.0


@pytest.mark.parametrize("v", [1e-4, 0.001, 0.0025, 0.01, 0.1, -1e-4, -0.003, -0.05, -0.5])
def test_lugre_settles_on_the_stribeck_curve(v: float) -> None:
    model = LuGreFriction(CURVE, SIGMA0, SIGMA1)
    # the bristle time constant is g / (sigma0 |v|); run 60 of them
    duration = 60.0 * CURVE.g(v) / (SIGMA0 * abs(v))
    force = run(model, v, duration, 600)
    expected = math.copysign(CURVE.g(v), v) + CURVE.viscous(v)
    assert force == pytest.approx(expected, rel=1e-10)
    z, zdot = model.state()
    assert z == pytest.approx(math.copysign(CURVE.g(v), v) / SIGMA0, rel=1e-12)
    assert abs(zdot) < 1e-12 * abs(v)


def test_lugre_explicit_sigma2_replaces_the_curve_viscous_term() -> None:
    model = LuGreFriction(CURVE, SIGMA0, SIGMA1, sigma2_viscous=77.0)
    force = run(model, -0.02, 0.1, 100)
    assert force == pytest.approx(-CURVE.g(-0.02) + 77.0 * -0.02, rel=1e-10)


def test_lugre_matches_002_discrete_update() -> None:
    # z_k = -a1 z_{k-1} + b0 v_k, a1 = -exp(-|v| h / g'), b0 = g' (1 + a1) / |v|, g' = g / sigma0
    model = LuGreFriction(CURVE, SIGMA0, SIGMA1)
    h = 4e-4
    z = 0.0
    for v in [0.001, 0.004, -0.002, -0.02, 0.0005, 0.3]:
        gp = CURVE.g(v) / SIGMA0
        a1 = -math.exp(-abs(v) * h / gp)
        b0 = gp * (1.0 + a1) / abs(v)
        z_prev = z
        z = -a1 * z + b0 * v
        force = model.step(v, h)
        assert model.state()[0] == pytest.approx(z, rel=1e-12, abs=1e-18)
        zdot = v - SIGMA0 * abs(v) * z / CURVE.g(v)
        assert force == pytest.approx(SIGMA0 * z + SIGMA1 * zdot + CURVE.viscous(v), rel=1e-9)
        assert z_prev != z


def test_lugre_matches_radau_for_piecewise_constant_velocity() -> None:
    model = LuGreFriction(CURVE, SIGMA0, SIGMA1)
    segments = [
        (0.002, 2e-3),
        (0.01, 1e-3),
        (-0.0005, 3e-3),
        (0.0, 1e-3),
        (-0.05, 1e-3),
        (0.1, 2e-3),
        (1e-5, 5e-3),
    ]
    z_ref = 0.0
    steps = 10
    for v, duration in segments:
        g = CURVE.g(v) if v != 0.0 else 1.0

        def rhs(_t: float, y: np.ndarray, v: float = v, g: float = g) -> list[float]:
            return [v - SIGMA0 * abs(v) * y[0] / g]

        ts = np.linspace(0.0, duration, steps + 1)
        sol = solve_ivp(
            rhs, (0.0, duration), [z_ref], method="Radau", rtol=1e-10, atol=1e-16, t_eval=ts
        )
        assert sol.success
        for k in range(steps):
            force = model.step(v, duration / steps)
            z_k = float(sol.y[0][k + 1])
            zdot_k = v - SIGMA0 * abs(v) * z_k / g
            assert model.state()[0] == pytest.approx(z_k, rel=1e-8, abs=1e-15)
            f_ref = SIGMA0 * z_k + SIGMA1 * zdot_k + CURVE.viscous(v)
            assert force == pytest.approx(f_ref, rel=1e-7, abs=1e-6)
        z_ref = float(sol.y[0][-1])


def test_lugre_is_stable_where_explicit_euler_diverges() -> None:
    sigma0, h, v = 1.0e5, 1e-3, 10.0
    model = LuGreFriction(CURVE, sigma0, 300.0)
    # explicit Euler is unstable above |v| = 2 g / (sigma0 h)
    assert abs(v) > 2.0 * CURVE.g(v) / (sigma0 * h)
    z_euler = 0.0
    bound = max(CURVE.g(0.0), CURVE.g(-0.0)) + 150.0 * abs(v) + 1e-9
    for k in range(200):
        vk = v if (k // 20) % 2 == 0 else -v
        force = model.step(vk, h)
        assert math.isfinite(force) and abs(force) <= bound + 300.0 * 2.0 * abs(v)
        if k % 20 >= 1:  # after a step in the same direction it sits on the curve
            assert force == pytest.approx(CURVE.steady_state(vk), rel=1e-9)
        g = CURVE.g(vk)
        z_euler += h * (vk - sigma0 * abs(vk) * z_euler / g)
    assert abs(z_euler) > 1e10 * CURVE.g(v) / sigma0  # the explicit update blew up


def test_lugre_holds_bristle_force_at_rest() -> None:
    model = LuGreFriction(CURVE, SIGMA0, SIGMA1)
    model.step(1e-4, 1e-4)
    z = model.state()[0]
    assert model.step(0.0, 1.0) == pytest.approx(SIGMA0 * z, rel=1e-15)
    assert model.state() == (z, 0.0)
    model.reset()
    assert model.state() == (0.0, 0.0)


# ------------------------------------------------------------------------------ validation


@pytest.mark.parametrize(
    "factory, name",
    [
        (lambda: DahlFriction(0.0, 1e5), "coulomb"),
        (lambda: DahlFriction(1.0, -1.0), "stiffness"),
        (lambda: DahlFriction(1.0, 1e5, exponent=0.0), "exponent"),
        (lambda: LuGreFriction(CURVE, 0.0, 1.0), "sigma0"),
        (lambda: LuGreFriction(CURVE, 1e5, -1.0), "sigma1"),
        (lambda: LuGreFriction(CURVE, 1e5, 1.0, sigma2_viscous=-2.0), "sigma2_viscous"),
        (
            lambda: LuGreFriction(
                StribeckCurve(StribeckParams(0.0, 0.0, 1.0, 0.01), NEG), 1e5, 1.0
            ),
            "curve.positive",
        ),
    ],
)
def test_invalid_parameters_raise_value_error_naming_them(factory: object, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        factory()  # type: ignore[operator]


@pytest.mark.parametrize("model", [DahlFriction(1.0, 1e5), LuGreFriction(CURVE, SIGMA0, SIGMA1)])
def test_negative_dt_is_rejected(model: FrictionModel) -> None:
    with pytest.raises(ValueError, match="dt"):
        model.step(0.1, -1e-3)
