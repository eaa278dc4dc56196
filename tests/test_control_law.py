"""ControlLaw: u = m a_r + F_c(v_r) + C(x_r - x_m) + extra terms, and the term record."""

from __future__ import annotations

import dataclasses

import pytest

from friction import FrictionModel, StaticFriction, StribeckCurve, StribeckParams
from hil.control import (
    HAPTICMASTER_K,
    HAPTICMASTER_MASS,
    PD,
    ControlLaw,
    ControlTerms,
    HapticMasterController,
)
from hil.reference import ReferenceSample, ReversalTrajectory
from kernel.errors import ConfigError

H = 1.0 / 2500.0
CURVE = StribeckCurve(
    StribeckParams(coulomb=33.0, static=43.0, viscous=150.0, stribeck_velocity=0.0025, shape=0.7),
    StribeckParams(coulomb=32.3, static=42.0, viscous=140.0, stribeck_velocity=0.003, shape=0.8),
)


class Recorder(FrictionModel):
    """A compensator that records what it was stepped with and returns 2 v [N]."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, float]] = []

    def step(self, velocity: float, dt: float) -> float:
        self.calls.append((velocity, dt))
        return 2.0 * velocity

    def reset(self) -> None:
        self.calls.clear()


class LastCommand:
    """An extra term that returns a tenth of the previous command (less its friction term)."""

    def __init__(self) -> None:
        self.seen: list[float] = []

    def step(
        self, ref: ReferenceSample, position: float, velocity: float, previous_command: float
    ) -> float:
        self.seen.append(previous_command)
        return 0.1 * previous_command

    def reset(self) -> None:
        self.seen.clear()


def test_terms_add_up_and_the_compensator_sees_the_reference_velocity() -> None:
    comp = Recorder()
    extra = LastCommand()
    pd = PD(1.0e4, 0.0, 100.0, h=H)
    law = ControlLaw(pd, H, mass=22.0, compensator=comp, extra_terms=[extra])
    ref = ReferenceSample(t=1.0, position=0.01, velocity=0.05, acceleration=0.1)
    first = law.step(ref, position=0.008, velocity=0.04)
    assert isinstance(first, ControlTerms)
    assert first.t == 1.0
    assert first.error == pytest.approx(0.002)
    assert first.velocity_error == pytest.approx(0.01)
    assert first.inertia == pytest.approx(2.2)
    assert first.friction == pytest.approx(0.1)
    assert first.feedback == pytest.approx(20.0)
    assert first.extra == (0.0,)
    assert first.total == pytest.approx(2.2 + 0.1 + 20.0)
    second = law.step(ref, position=0.008, velocity=0.04)
    assert extra.seen == [0.0, first.total - first.friction]
    assert second.extra == pytest.approx((0.1 * (first.total - first.friction),))
    assert second.total == pytest.approx(
        second.inertia + second.friction + second.feedback + second.extra[0]
    )
    assert comp.calls == [(0.05, H), (0.05, H)]  # reference velocity, not the measured one
    with pytest.raises(dataclasses.FrozenInstanceError):
        first.total = 0.0  # type: ignore[misc]
    law.reset()
    assert comp.calls == [] and extra.seen == []


def test_static_compensator_adds_the_friction_of_the_reference_velocity() -> None:
    law = ControlLaw(PD(1.0e4, 0.0, 100.0, h=H), H, compensator=StaticFriction(CURVE))
    for v in (0.1, -0.05, 0.0):
        terms = law.step(ReferenceSample(0.0, 0.0, v, 0.0), 0.0, 0.0)
        assert terms.friction == pytest.approx(CURVE.steady_state(v))
        assert terms.total == pytest.approx(terms.friction)


def test_velocity_error_goes_to_the_feedback_when_asked() -> None:
    pd = PD(1.0, 50.0, 100.0, h=H)
    law = ControlLaw(pd, H, use_velocity_error=True)
    twin = PD(1.0, 50.0, 100.0, h=H)
    ref = ReferenceSample(0.0, 0.0, 0.2, 0.0)
    assert law.step(ref, 0.0, 0.1).feedback == pytest.approx(twin.step(0.0, 0.1))


def test_inertia_feedforward_tracks_the_reversal_trajectory_on_a_pure_mass() -> None:
    # ZOH double integrator with the exact mass: the feedforward alone reproduces the
    # piecewise-constant-acceleration reference at every sample (phase boundaries fall on
    # samples), so the feedback has nothing to do.
    ref = ReversalTrajectory(cycles=1)
    c = HapticMasterController(HAPTICMASTER_K, h=H)
    law = ControlLaw(c, H, mass=HAPTICMASTER_MASS)
    x = v = 0.0
    worst = 0.0
    for k in range(round(ref.duration / H)):
        terms = law.step(ref.sample(k / 2500.0), x, v)
        worst = max(worst, abs(terms.error))
        a = terms.total / HAPTICMASTER_MASS
        x += v * H + 0.5 * a * H * H
        v += a * H
    assert worst < 1e-12
    assert x == pytest.approx(ref.top, abs=1e-12)


def test_configuration_errors() -> None:
    hm = HapticMasterController(HAPTICMASTER_K, h=H)
    with pytest.raises(ConfigError) as info:
        ControlLaw(hm, H, use_velocity_error=True)
    assert info.value.key == "use_velocity_error"
    with pytest.raises(ConfigError) as info:
        ControlLaw(hm, 1.0 / 2000.0)
    assert info.value.key == "h"
    with pytest.raises(ConfigError) as info:
        ControlLaw(hm, H, mass=-1.0)
    assert info.value.key == "mass"


@pytest.mark.parametrize(
    "compensate, observe", [(False, False), (True, False), (False, True), (True, True)]
)
def test_a_dob_and_a_compensator_add_up_to_the_friction_not_twice(
    compensate: bool, observe: bool
) -> None:
    """A 22.1 kg mass with 002's static friction sliding at -0.1 m/s under PD: without
    compensation the error is F / k; the compensator, the DOB, or both remove it (both must
    not overcompensate: the DOB estimates what the feedforward leaves)."""
    from hil.control.dob import DisturbanceObserver
    from hil.reference.base import ReferenceSample as Sample

    m, v_ref, kp, kd = 22.1, -0.1, 2.0e5, 2.0e3
    friction = CURVE.steady_state(v_ref)  # -46.3 N
    law = ControlLaw(
        PD(kp, kd, 400.0, h=H),
        H,
        mass=m,
        compensator=StaticFriction(CURVE) if compensate else None,
        extra_terms=[DisturbanceObserver(20.0, H, m)] if observe else [],
        use_velocity_error=True,
    )
    x, v = 0.0, v_ref
    error = 0.0
    for k in range(round(2.0 / H)):
        t = k * H
        terms = law.step(Sample(t, v_ref * t, v_ref, 0.0), x, v)
        error = terms.error
        a = (terms.total - CURVE.steady_state(v)) / m
        x += v * H + 0.5 * a * H * H
        v += a * H
    if compensate or observe:
        assert abs(error) < 1e-3 * abs(friction) / kp
    else:
        assert error == pytest.approx(friction / kp, rel=1e-3)
