"""The compensators of 000, 001 and 002 against hand-computed values and reference solvers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from drive_emulator.presets import load_preset
from drive_emulator.truth import build_friction_truth
from friction import GMSFriction, StribeckCurve, StribeckParams
from friction.arctan import ArctanFriction, OneSidedArctanFriction
from friction.sinc import released_displacement, sinc, sinc_shape, solve_sinc_ratio
from hil.compensation import (
    ClassicCompensator,
    CompensatorSum,
    ModelFeedforward,
    PatternClassifier,
    SincCompensator,
    VelocityPattern,
    build_compensator,
)
from hil.compensation.presets import identified_parameters
from hil.control.dob import DisturbanceObserver
from hil.reference.base import ReferenceSample
from kernel.errors import ConfigError, ModelError

# 002 Table 5.1
POS = StribeckParams(coulomb=33.0, static=43.0, viscous=150.0, stribeck_velocity=0.0025, shape=0.7)
NEG = StribeckParams(coulomb=32.3, static=42.0, viscous=140.0, stribeck_velocity=0.003, shape=0.8)
CURVE = StribeckCurve(POS, NEG)
H = 1.0 / 2500.0
A0, XS = 1273.0, 10e-6  # 000: 2.431 N m on a 12 mm lead, 10 um


def sample(
    t: float, position: float = 0.0, velocity: float = 0.0, acc: float = 0.0
) -> ReferenceSample:
    return ReferenceSample(t, position, velocity, acc)


# ---------------------------------------------------------------------------- sinc (000)


def test_sinc_model_is_minus_a0_at_zero_and_a0_at_xs() -> None:
    """000 eq. 5: u = 2 A0 sinc(pi sqrt(x/xs) - pi) - A0."""

    def u(x: float) -> float:
        return A0 * (2.0 * sinc_shape(x, XS) - 1.0)

    assert u(0.0) == -A0
    assert u(XS) == A0
    assert u(2 * XS) == A0 and u(-XS) == -A0
    # x = xs / 4: sqrt = 1/2, t = -pi/2, sinc = 2/pi
    assert u(XS / 4) == pytest.approx(A0 * (4.0 / math.pi - 1.0), rel=1e-14)
    assert sinc(0.0) == 1.0 and sinc(math.pi) == pytest.approx(0.0, abs=1e-16)


@pytest.mark.parametrize("m", [1e-9, 1e-4, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 1 - 1e-6])
def test_newton_solves_sin_q_equals_m_q_to_1e12(m: float) -> None:
    q = solve_sinc_ratio(m)
    assert 0.0 < q < math.pi
    assert abs(math.sin(q) - m * q) <= 1e-12
    reference = brentq(lambda x: math.sin(x) - m * x, 1e-9, math.pi, xtol=1e-15)
    assert q == pytest.approx(reference, abs=1e-9)


def test_newton_over_the_whole_interval() -> None:
    for m in np.linspace(0.0, 1.0, 1001)[1:-1]:
        q = solve_sinc_ratio(float(m))
        assert abs(math.sin(q) - m * q) <= 1e-12, m


@pytest.mark.parametrize("m", [0.0, 1.0, -0.2, 1.5, math.nan, math.inf])
def test_newton_fails_clearly_outside_the_open_interval(m: float) -> None:
    with pytest.raises(ModelError, match=r"0 < M < 1"):
        solve_sinc_ratio(m)


def test_released_displacement_satisfies_eq_6() -> None:
    for torque in (-0.9 * A0, -0.3 * A0, 0.0, 0.5 * A0, 0.99 * A0):
        delta = released_displacement(torque, A0, XS)
        assert 0.0 < delta < XS
        q = math.pi * math.sqrt(delta / XS) - math.pi
        assert -2.0 * A0 * sinc(q) + A0 == pytest.approx(torque, abs=1e-9 * A0)
    # T_b = 0: M = 1/2, q = 1.895494267..., delta = xs (1 - q/pi)^2
    q = brentq(lambda x: math.sin(x) - 0.5 * x, 1.0, 3.0, xtol=1e-15)
    assert released_displacement(0.0, A0, XS) == pytest.approx(
        XS * (1 - q / math.pi) ** 2, rel=1e-12
    )
    with pytest.raises(ModelError):
        released_displacement(A0, A0, XS)


# ------------------------------------------------------------- pattern classifier (000)


def _labels(
    velocities: list[float], accelerations: list[float], eps: float = 1e-4
) -> list[VelocityPattern | None]:
    c = PatternClassifier(eps)
    return [c.update(v, a) for v, a in zip(velocities, accelerations, strict=True)]


def _through_zero(start: float, acc: float, n: int) -> tuple[list[float], list[float]]:
    v = [start + acc * k * H for k in range(n)]
    return v, [acc] * n


def test_classifier_labels_reversals() -> None:
    v, a = _through_zero(0.002, -0.1, 100)  # 0.002 m/s -> -0.002 m/s
    labels = _labels(v, a)
    assert set(labels) == {None, VelocityPattern.P2N}
    zone = [lab for vel, lab in zip(v, labels, strict=True) if abs(vel) <= 1e-4]
    assert zone and all(lab is VelocityPattern.P2N for lab in zone)
    assert all(lab is None for vel, lab in zip(v, labels, strict=True) if abs(vel) > 1e-4)
    v, a = _through_zero(-0.002, 0.1, 100)
    assert set(_labels(v, a)) == {None, VelocityPattern.N2P}


def test_classifier_labels_stop_and_restart_including_zero_acceleration_samples() -> None:
    # positive -> brake -> dwell at v = 0 with a = 0 -> accelerate positive again
    brake_v, brake_a = _through_zero(0.002, -0.1, 51)  # ends at v = 0
    dwell_v, dwell_a = [0.0] * 40, [0.0] * 40
    go_v = [0.1 * k * H for k in range(1, 60)]
    go_a = [0.1] * len(go_v)
    labels = _labels(brake_v + dwell_v + go_v, brake_a + dwell_a + go_a)
    dwell = labels[len(brake_v) : len(brake_v) + 40]
    assert all(lab is VelocityPattern.P2N for lab in dwell)  # a = 0 holds p_k = -1
    restart = labels[len(brake_v) + 40]
    assert restart is VelocityPattern.P2P
    assert labels[-1] is None  # moving again beyond epsilon
    # and the mirror: negative -> stop -> negative
    labels = _labels([-x for x in brake_v + dwell_v + go_v], [-x for x in brake_a + dwell_a + go_a])
    assert labels[len(brake_v) + 10] is VelocityPattern.N2P
    assert labels[len(brake_v) + 40] is VelocityPattern.N2N


def test_classifier_has_no_pattern_from_rest() -> None:
    assert _labels([0.0, 0.0, 5e-5, 2e-4], [0.0, 0.1, 0.1, 0.1]) == [None, None, None, None]
    with pytest.raises(ModelError):
        PatternClassifier(0.0)


# ---------------------------------------------------------------- sinc compensator (000)


def _sinc_compensator() -> SincCompensator:
    return SincCompensator(A0, XS, epsilon=1e-4, decay_displacement=1e-3)


def test_sinc_compensator_reversal_follows_eq_5() -> None:
    """A constant-deceleration reversal at r = 0.01 m: +A0 before, -A0 after xs, eq. 5 between."""
    comp = _sinc_compensator()
    acc, t_rev, r_rev = -0.1, 0.05, 0.01
    out: list[tuple[float, float]] = []
    for k in range(int(0.1 / H) + 1):
        t = k * H
        v = acc * (t - t_rev)
        r = r_rev + 0.5 * acc * (t - t_rev) ** 2
        out.append((r, comp.step(sample(t, r, v, acc), 0.0, 0.0)))
    before = [f for k, (r, f) in enumerate(out) if k * H < t_rev - 0.01]
    assert all(f == pytest.approx(A0) for f in before[len(before) // 2 :])
    assert comp.pattern is VelocityPattern.P2N
    # after the turn: u = -A0 (2 s(x) - 1) with x = r0 - r, r0 the turning point (within a sample)
    for k, (r, f) in enumerate(out):
        if k * H > t_rev + 0.001:
            x = r_rev - r
            assert f == pytest.approx(-A0 * (2 * sinc_shape(x, XS) - 1), abs=2e-3 * A0)
    assert out[-1][1] == pytest.approx(-A0)


def test_sinc_compensator_restart_releases_delta_and_decays_over_xm() -> None:
    """P2P (000 eq. 6-8): after a stop with the torque down to T_b, u = A0 + (A0 - T_b) b(y)."""
    comp = _sinc_compensator()
    t, r = 0.0, 0.0
    # positive motion, brake to a stop at r = 0
    for k in range(200):
        v = 0.1 * (200 - k) * H
        comp.step(sample(t, r - 0.5 * v * v / 0.1, v, -0.1), 0.0, A0)
        t += H
    tb = 0.5 * A0  # the drive was asked for half the Coulomb level at rest
    for _ in range(50):
        comp.step(sample(t, 0.0, 0.0, 0.0), 0.0, tb)
        t += H
    delta = released_displacement(tb, A0, XS)
    forces = []
    for k in range(1, 4000):
        v = 0.1 * k * H
        y = 0.5 * 0.1 * (k * H) ** 2
        forces.append((y, comp.step(sample(t, y, v, 0.1), 0.0, tb)))
        t += H
    assert comp.pattern is VelocityPattern.P2P
    for y, f in forces:
        if y < delta:
            expected = A0 + (A0 - tb) * sinc_shape(y, delta)
        elif y - delta < 1e-3:
            expected = A0 + (A0 - tb) * sinc(math.pi * math.sqrt((y - delta) / 1e-3))
        else:
            expected = A0
        assert f == pytest.approx(expected, rel=1e-12, abs=1e-9)
    peak = max(f for _, f in forces)
    assert peak == pytest.approx(A0 + (A0 - tb), rel=1e-3)  # reached at y = delta
    assert forces[-1][1] == pytest.approx(A0)


def test_sinc_compensator_first_motion_builds_from_zero() -> None:
    comp = _sinc_compensator()
    assert comp.step(sample(0.0, 0.0, 0.0, 0.0), 0.0, 0.0) == 0.0
    f = comp.step(sample(H, XS / 4, 0.01, 0.0), 0.0, 0.0)
    assert f == pytest.approx(A0 * 2.0 / math.pi)


# --------------------------------------------------------------- classic and arctan (002)


def test_classic_switches_on_the_sign_of_the_effort_at_rest() -> None:
    comp = ClassicCompensator(CURVE)
    assert comp.step(sample(0, velocity=0.01), 0.0, 0.0) == pytest.approx(CURVE.steady_state(0.01))
    assert comp.step(sample(0, velocity=-0.01), 5.0, 0.0) == pytest.approx(
        CURVE.steady_state(-0.01)
    )
    assert comp.step(sample(0), 3.0, 0.0) == 43.0  # Fs+
    assert comp.step(sample(0), -3.0, 0.0) == -42.0  # -Fs-
    assert comp.step(sample(0), 0.0, 0.0) == 0.0


def test_regular_arctan_is_eq_6_5() -> None:
    alpha = 970.0
    model = ArctanFriction(CURVE, alpha)
    # v = 1/alpha: arctan(1) = pi/4, so F = Fc / 2 + Fv / alpha
    assert model.step(1 / alpha, H) == pytest.approx(33.0 / 2 + 150.0 / alpha, rel=1e-14)
    assert model.step(-1 / alpha, H) == pytest.approx(-32.3 / 2 - 140.0 / alpha, rel=1e-14)
    assert model.step(0.0, H) == 0.0


def test_one_sided_arctan_keeps_full_coulomb_while_braking_then_builds_up() -> None:
    alpha = 970.0
    model = OneSidedArctanFriction(CURVE, alpha)
    # start from rest: builds from 0 (regular arctan)
    assert model.step(1 / alpha, H) == pytest.approx(33.0 / 2 + 150.0 / alpha, rel=1e-12)
    # accelerate past the release velocity, then brake to zero: the full static model
    for v in np.linspace(0.005, 0.1, 50):
        model.step(float(v), H)
    for v in np.linspace(0.1, 1e-6, 400):
        assert model.step(float(v), H) == pytest.approx(CURVE.steady_state(float(v)), rel=1e-14)
    held = CURVE.steady_state(1e-6)  # the static model at the end of the braking (~Fs)
    assert model.step(0.0, H) == held  # at rest the last force is held
    # after the reversal: from the held level to -Fc-; at |v| = 1/alpha half the swing
    v = -1 / alpha
    expected = held + (-32.3 - held) * 0.5 + 140.0 * v
    assert model.step(v, H) == pytest.approx(expected, rel=1e-12)
    assert model.state() == (1.0, -1.0)
    # back on the static model past the release velocity
    v_release = math.tan(0.5 * math.pi * 0.98) / alpha
    assert model.release_velocity == pytest.approx(v_release)
    assert model.step(-1.01 * v_release, H) == pytest.approx(CURVE.steady_state(-1.01 * v_release))
    assert model.state() == (0.0, -1.0)
    # a reversal inside the arctan domain builds from where the force was, continuously
    model.step(0.002, H)
    level = model.step(0.003, H)
    assert model.state() == (1.0, 1.0)
    after = model.step(-1e-7, H)
    assert after == pytest.approx(level, abs=0.01)  # arctan(alpha 1e-7) ~ 1e-4
    assert model.state() == (1.0, -1.0)
    # a stop and restart in the same direction stays static
    model.step(0.1, H)  # the reversal back
    model.step(0.1, H)  # beyond the release velocity: static
    model.step(0.0, H)
    assert model.step(0.01, H) == pytest.approx(CURVE.steady_state(0.01))
    assert model.state() == (0.0, 1.0)
    with pytest.raises(ModelError):
        OneSidedArctanFriction(CURVE, alpha, release_fraction=1.0)


# ------------------------------------------------------- dynamic models settle on g(v)


@pytest.mark.parametrize("kind", ["lugre", "gms", "gms-directional"])
@pytest.mark.parametrize("velocity", [0.002, 0.02, -0.002, -0.05])
def test_dynamic_compensators_settle_on_the_stribeck_curve(kind: str, velocity: float) -> None:
    params = identified_parameters(
        "hapticmaster-z", "gms" if kind == "gms-directional" else kind, "t"
    )
    if kind == "gms-directional":
        params["gms_negative"] = {"stiffnesses": [2e6, 5e5, 1e5], "fractions": [0.5, 0.3, 0.2]}
        params["gms"] = {
            "stiffnesses": [1e7, 1e6, 1e5],
            "saturation_forces": [10.0, 10.0, 20.0],
            "attraction": 1e4,
        }
    comp = build_compensator(kind, params, "test", H)
    assert comp is not None
    force = 0.0
    for k in range(int(2.0 / H)):
        force = comp.step(sample(k * H, velocity=velocity), 0.0, 0.0)
    assert force == pytest.approx(CURVE.steady_state(velocity), rel=1e-6)


def test_compensators_are_the_emulators_own_models() -> None:
    """One library: the GMS compensator is the class the emulator's ground truth steps."""
    comp = build_compensator("gms", identified_parameters("hapticmaster-z", "gms", "t"), "t", H)
    assert isinstance(comp, ModelFeedforward) and type(comp.model) is GMSFriction
    truth = build_friction_truth(load_preset("hapticmaster-z").axis(None).friction, 1)
    assert type(truth.model) is GMSFriction


def test_static_plus_gms_is_the_sum_of_its_parts() -> None:
    params = {
        "positive": {"coulomb": 20.0, "static": 25.0, "viscous": 100.0, "stribeck_velocity": 0.003},
        "gms": {
            "positive": {"coulomb": 10.0, "static": 12.0, "stribeck_velocity": 0.002},
            "stiffnesses": [1e7, 1e6],
            "fractions": [0.6, 0.4],
            "attraction": 1e4,
        },
    }
    comp = build_compensator("static+gms", params, "t", H)
    assert isinstance(comp, CompensatorSum)
    static = build_compensator("static", {"positive": params["positive"]}, "t", H)
    gms_params = dict(params["gms"])
    gms_curve = gms_params.pop("positive")
    gms = build_compensator("gms", {"positive": gms_curve, "gms": gms_params}, "t", H)
    assert static is not None and gms is not None
    for k, v in enumerate(np.sin(np.linspace(0.0, 12.0, 600)) * 0.01):
        ref = sample(k * H, velocity=float(v))
        expected = static.step(ref, 0.0, 0.0) + gms.step(ref, 0.0, 0.0)
        assert comp.step(ref, 0.0, 0.0) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_every_kind_builds_from_the_identified_parameters_or_says_what_is_missing() -> None:
    from hil.compensation.presets import COMPENSATOR_PRESETS
    from kernel.tables import read_toml

    shipped = 0
    for plant in COMPENSATOR_PRESETS.names():
        for kind in read_toml(COMPENSATOR_PRESETS.path(plant))["kinds"]:
            params = identified_parameters(plant, kind, "t")
            assert build_compensator(kind, params, "t", H) is not None, (plant, kind)
            shipped += 1
    assert shipped == 7  # hapticmaster-z: 6 kinds, ballscrew-x: sinc
    with pytest.raises(ConfigError, match=r"gms-directional.*hapticmaster-z"):
        identified_parameters("hapticmaster-z", "gms-directional", "trial.toml")
    with pytest.raises(ConfigError, match=r"'compensator\.alpha'"):
        build_compensator("arctan", identified_parameters("hapticmaster-z", "classic", "t"), "t", H)
    with pytest.raises(ConfigError, match=r"'compensator\.lugre': missing"):
        build_compensator("lugre", {**identified_parameters("hapticmaster-z", "gms", "t")}, "t", H)
    directional = build_compensator(
        "gms-directional",
        {
            **identified_parameters("hapticmaster-z", "gms", "t"),
            "gms_negative": {"stiffnesses": [1e7, 1e6, 2e5, 5e4], "fractions": [0.25] * 4},
        },
        "t",
        H,
    )
    assert isinstance(directional, ModelFeedforward)
    assert type(directional.model) is GMSFriction  # the library's class, with two sets
    assert [e.stiffness for e in directional.model.negative] == [1e7, 1e6, 2e5, 5e4]
    assert directional.model.negative != directional.model.elements
    with pytest.raises(ConfigError, match=r"'compensator\.gms_negative\.stiffnesses'"):
        build_compensator(
            "gms-directional",
            {
                **identified_parameters("hapticmaster-z", "gms", "t"),
                "gms_negative": {"stiffnesses": [1e7], "fractions": [1.0]},
            },
            "t",
            H,
        )


# ------------------------------------------------------------------- disturbance observer


def test_dob_estimates_a_constant_disturbance_with_its_first_order_lag() -> None:
    """Rigid mass m dv/dt = u - d, stepped exactly; the estimate is d (1 - a^(n-1))."""
    m, d, f = 22.0, 30.0, 20.0
    dob = DisturbanceObserver(f, H, m)
    a = math.exp(-2 * math.pi * f * H)
    v, u_prev = 0.0, 0.0
    for n in range(1, 400):
        u_extra = dob.step(sample(n * H), 0.0, v, u_prev)
        assert u_extra == pytest.approx(d * (1 - a ** (n - 1)), rel=1e-9, abs=1e-9)
        u = 5.0 * math.sin(n * 0.01) + u_extra  # any other command: the estimate does not care
        v += (u - d) * H / m  # exact for u held over the cycle
        u_prev = u
    assert dob.estimate == pytest.approx(d, rel=1e-6)
    with pytest.raises(ConfigError, match="bandwidth"):
        DisturbanceObserver(1300.0, H, m)  # above Nyquist (1250 Hz)
