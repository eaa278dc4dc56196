"""Mechanics of the emulated axes against analytic solutions (friction off)."""

from __future__ import annotations

import math
from dataclasses import astuple

import numpy as np
import pytest

from drive_emulator.mechanics import MassChain, discretize
from drive_emulator.plant import LeadScrewAxis
from kernel.errors import ConfigError
from tests.conftest import axis_with

NO_FLAWS = {
    "friction": {"model": "none"},
    "ripple": None,
    "timing": {"substeps": 8, "latency": 0.0, "jitter": 0.0},
}


def test_constant_force_gives_a_equals_f_over_m() -> None:
    params = axis_with("hapticmaster-z", "z", NO_FLAWS)
    axis = LeadScrewAxis(params, seed=1)
    masses = axis.chain.masses
    force = 20.0  # N at the nut
    axis.command_torque(force * axis.radius)
    cycles = 2500
    for _ in range(cycles):
        axis.advance(axis.period)
    t = cycles * axis.period
    truth = axis.truth()
    n = len(masses)
    state = axis._state
    centre = sum(m * x for m, x in zip(masses, state[:n], strict=True)) / sum(masses)
    centre_v = sum(m * v for m, v in zip(masses, state[n:], strict=True)) / sum(masses)
    total = sum(masses)
    assert centre == pytest.approx(force * t**2 / (2 * total), rel=1e-9)
    assert centre_v == pytest.approx(force * t / total, rel=1e-9)
    # total mass is the document's ~22 kg lumped moving mass (002)
    assert total == pytest.approx(22.0, rel=0.05)
    assert truth.applied_force == pytest.approx(force, rel=1e-12)


def test_ballscrew_rigid_limit_matches_nominal_plant_of_000() -> None:
    """P_n(s) = K_tau / (J s^2 + B s), J = J_r + M_t R^2, B = B_r + C_t R^2 (000 Table 1)."""
    params = axis_with("ballscrew-x", "x", NO_FLAWS)
    axis = LeadScrewAxis(params, seed=1)
    R = 12e-3 / (2 * math.pi)
    J = 9.00e-3 + 2.73 * R**2
    B = 6.35e-2 + 1.00e4 * R**2
    torque = 0.5  # N m
    axis.command_torque(torque)
    angles = []
    for _ in range(1000):
        axis.advance(axis.period)
        angles.append(axis.truth().motor_position / R)
    t = np.arange(1, 1001) * axis.period
    expected = torque / B * (t - J / B * (1.0 - np.exp(-B * t / J)))
    # the screw compliance (1.88e8 N/m) costs only a tiny lag against the rigid model
    np.testing.assert_allclose(angles[99:], expected[99:], rtol=2e-3)
    assert angles[-1] == pytest.approx(expected[-1], rel=2e-4)


def test_hapticmaster_modes_are_the_measured_50_and_870_hz() -> None:
    two_mass = LeadScrewAxis(axis_with("hapticmaster-z", "z", NO_FLAWS), seed=0)
    freqs = two_mass.chain.natural_frequencies()
    assert freqs[0] == pytest.approx(0.0, abs=1e-6)
    assert freqs[1] == pytest.approx(50.0, rel=1e-6)
    with_torsion = dict(NO_FLAWS, **{"transmission.torsion": True})
    three_mass = LeadScrewAxis(axis_with("hapticmaster-z", "z", with_torsion), seed=0)
    f3 = three_mass.chain.natural_frequencies()
    assert f3[1] == pytest.approx(50.0, rel=0.02)  # the screw side split: 49.45 Hz
    # the torsion is the whole chain's mode at 870 Hz, not the rotor-screw pair's alone
    # (which the coupling to the load would raise to 879.5 Hz)
    assert f3[2] == pytest.approx(870.0, rel=1e-6)


def test_torsion_resonance_is_the_chains_mode_or_refused() -> None:
    """The shaft stiffness that puts the 3-mass chain's highest mode at torsion_resonance is
    exact close to the screw-load mode too (150 Hz on the HapticMaster); a resonance at or
    below that mode (the rotor decoupled: 138 Hz) no shaft gives: refused, naming the key."""
    for f in (870.0, 150.0):
        changes = {"transmission.torsion": True, "transmission.torsion_resonance": f}
        axis = LeadScrewAxis(axis_with("hapticmaster-z", "z", dict(NO_FLAWS, **changes)), seed=0)
        assert axis.chain.natural_frequencies()[2] == pytest.approx(f, rel=1e-9)
    m1, m2, m3 = axis.chain.masses
    k2 = axis.chain.couplings[1]
    assert k2 == pytest.approx((2.0 * math.pi * 50.0) ** 2 * (m1 + m2) * m3 / (m1 + m2 + m3))
    screw_load = math.sqrt(k2 * (1.0 / m2 + 1.0 / m3)) / (2.0 * math.pi)  # the rotor free
    assert screw_load == pytest.approx(138.0, abs=0.5)
    changes = {"transmission.torsion": True, "transmission.torsion_resonance": 120.0}
    with pytest.raises(ConfigError, match="torsion_resonance") as err:
        axis_with("hapticmaster-z", "z", dict(NO_FLAWS, **changes))
    assert "138" in str(err.value)


def test_exact_discretization_matches_free_oscillation() -> None:
    """Two masses on a spring, released stretched: the relative motion is cos(w t) exactly."""
    chain = MassChain((2.0, 3.0), (1.88e8,), (0.0,), (0.0, 0.0))
    mu = 2.0 * 3.0 / 5.0
    w = math.sqrt(1.88e8 / mu)
    d = discretize(chain, 1e-4)  # w h = 1.25: far beyond what explicit schemes tolerate
    s = [1e-6, 0.0, 0.0, 0.0]
    for k in range(1, 2001):
        s = [sum(a * x for a, x in zip(row, s, strict=True)) for row in d.ad]
        assert s[0] - s[1] == pytest.approx(1e-6 * math.cos(w * k * 1e-4), abs=1e-15)


def test_command_latency_delays_the_torque() -> None:
    latency = 1.5e-4
    params = axis_with(
        "hapticmaster-z",
        "z",
        dict(NO_FLAWS, timing={"substeps": 8, "latency": latency, "jitter": 0.0}),
    )
    axis = LeadScrewAxis(params, seed=0)
    force = 10.0
    axis.command_torque(force * axis.radius)
    axis.advance(axis.period)
    masses = axis.chain.masses
    n = len(masses)
    momentum = sum(m * v for m, v in zip(masses, axis._state[n:], strict=True))
    assert momentum == pytest.approx(force * (axis.period - latency), rel=1e-9)


def test_amplifier_saturates_at_peak_current() -> None:
    axis = LeadScrewAxis(axis_with("hapticmaster-z", "z", NO_FLAWS), seed=0)
    axis.command_torque(10.0)  # far above 0.068 N m/A * 20 A
    axis.advance(axis.period)
    assert axis.feedback().torque == pytest.approx(0.068 * 20.0)
    assert axis.truth().applied_force == pytest.approx(0.068 * 20.0 / axis.radius)


def test_the_unrolled_two_mass_loop_is_the_generic_one() -> None:
    """The hot path of two-mass presets (unrolled arithmetic) against the generic chain code."""
    params = axis_with("hapticmaster-z", "z", {})
    fast, generic = LeadScrewAxis(params, seed=9), LeadScrewAxis(params, seed=9)
    generic.unrolled = False
    for k in range(2000):
        for axis in (fast, generic):
            axis.command_torque(0.4 * math.sin(k / 60))
            axis.advance(axis.period)
        truth_fast, truth_generic = astuple(fast.truth()), astuple(generic.truth())
        assert truth_fast == pytest.approx(truth_generic, rel=1e-9, abs=1e-15)
        assert fast.feedback().position_counts == generic.feedback().position_counts


@pytest.mark.parametrize("unrolled", [True, False])
def test_preparing_the_pre_latency_substeps_changes_nothing(unrolled: bool) -> None:
    """prepare() only moves work earlier: with the full preset (GMS friction, ripple, latency,
    jitter, tacho) every feedback and truth record is bit for bit the same, and the truth
    between prepare() and advance() is still that of the cycle's start."""
    plain, early = (LeadScrewAxis(axis_with("hapticmaster-z", "z", {}), seed=3) for _ in "ab")
    plain.unrolled = early.unrolled = unrolled
    assert early._cycle.leading == 1  # 100 us latency, 100 us sub-steps
    for k in range(600):
        torque = 0.7 * math.sin(2 * math.pi * k / 500.0) * plain.radius * 80.0
        for axis in (plain, early):
            axis.command_torque(torque)
            axis.advance(axis.period)
        assert early.feedback() == plain.feedback()
        assert early.truth() == plain.truth()
        early.prepare(early.period)
        early.prepare()  # idempotent
        assert early.truth() == plain.truth()
    assert plain.truth().motor_velocity != 0.0


def test_prepare_takes_the_period_of_the_coming_cycle() -> None:
    """prepare(period) begins a cycle of that period; a period given to advance() after
    prepare() applies from the cycle after (the drive had begun it)."""
    timing = {"timing": {"substeps": 4, "latency": 1e-4, "jitter": 0.0}}
    axis = LeadScrewAxis(axis_with("hapticmaster-z", "z", NO_FLAWS | timing), seed=1)
    period = axis.period
    axis.command_torque(0.01)
    axis.advance(period)
    start = axis.truth().t
    axis.prepare(2 * period)
    axis.advance(2 * period)
    assert axis.truth().t == pytest.approx(start + 2 * period)
    axis.prepare(2 * period)
    axis.advance(period)  # prepared for 2 periods: finishes that one
    assert axis.truth().t == pytest.approx(start + 4 * period)
    axis.advance(period)
    assert axis.truth().t == pytest.approx(start + 5 * period)


def test_the_truth_counts_the_cycles_from_zero_and_prepare_is_no_cycle() -> None:
    axis = LeadScrewAxis(axis_with("hapticmaster-z", "z", NO_FLAWS), seed=1)
    assert axis.truth().cycle == -1  # nothing has run yet (a state the drive never streams)
    for k in range(5):
        axis.advance(axis.period)
        assert axis.truth().cycle == k
        axis.prepare(axis.period)
        assert axis.truth().cycle == k  # the cycle begun is not over


def test_truth_between_prepare_and_advance_shows_the_new_command() -> None:
    axis = LeadScrewAxis(axis_with("hapticmaster-z", "z", {}), seed=1)
    axis.command_torque(0.05)
    axis.advance(axis.period)
    axis.prepare(axis.period)
    axis.command_torque(0.0)  # a fault removes the torque
    assert axis.truth().commanded_torque == 0.0
    with pytest.raises(RuntimeError, match="after prepare"):
        axis.set_state([0.0, 0.0], [0.0, 0.0])
