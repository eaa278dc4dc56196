"""The emulated axes with their friction truth: presliding, break-away, hysteresis memory, the
friction-velocity map of 002 Table 5.1, LuGre stick-slip against a stiff reference solver, and
convergence in the sub-step."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import curve_fit

from drive_emulator.params import FrictionParams, LuGreParams
from drive_emulator.plant import LeadScrewAxis
from friction import StribeckCurve, StribeckParams
from tests.conftest import axis_with

QUIET = {"ripple": None, "timing": {"substeps": 8, "latency": 0.0, "jitter": 0.0}}
NO_VARIATION = {"friction.variation": None}
TABLE_5_1 = {  # 002 Table 5.1: Fc, Fs, Fv per direction
    "positive": (33.0, 43.0, 150.0),
    "negative": (32.3, 42.0, 140.0),
}


def _drive_force(axis: LeadScrewAxis, forces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply a force [N] per cycle at the nut; return motor positions [m] and velocities."""
    xs, vs = np.empty(len(forces)), np.empty(len(forces))
    for k, f in enumerate(forces):
        axis.command_torque(f * axis.radius)
        axis.advance(axis.period)
        t = axis.truth()
        xs[k], vs[k] = t.motor_position, t.motor_velocity
    return xs, vs


def _ramp(points: list[float], seconds_per_leg: float, rate: float) -> np.ndarray:
    legs = [
        np.linspace(a, b, int(seconds_per_leg * rate), endpoint=False)
        for a, b in itertools.pairwise(points)
    ]
    return np.concatenate([*legs, [points[-1]]])


def test_presliding_below_breakaway_and_sliding_above() -> None:
    axis = LeadScrewAxis(axis_with("hapticmaster-z", "z", QUIET), seed=3)
    local_breakaway = 42.0 * axis.friction.scale_at(0.0)  # the lower (negative) Fs, scaled
    peak = 0.9 * local_breakaway
    forces = _ramp([0.0, -peak, peak, -peak, peak], 1.0, axis.params.cycle_rate)
    xs, vs = _drive_force(axis, forces)
    quarter = len(forces) // 4
    span = xs[2 * quarter] - xs[quarter]  # from the -peak tip to the +peak tip
    # 002: presliding about 30 counts = 1.52e-4 m
    assert 0.5 * 1.52e-4 < span < 2.0 * 1.52e-4
    assert np.max(np.abs(xs)) < 3e-4  # no gross sliding
    assert np.max(np.abs(vs)) < 2e-3
    # above break-away it slides: 20 % over Fs for half a second moves it by centimetres
    axis.place()
    xs, _ = _drive_force(axis, np.full(1250, 1.2 * 43.0 * axis.friction.profile.max_scale))
    assert xs[-1] > 5e-3


def _smooth_ramp(points: list[float], seconds_per_leg: float, rate: float) -> np.ndarray:
    """Half-cosine transitions between the points: the force rate is zero at every tip, so the
    50 Hz structural mode is not kicked at the reversals."""
    n = int(seconds_per_leg * rate)
    u = np.arange(1, n + 1) / n
    return np.concatenate(
        [a + (b - a) * (1 - np.cos(np.pi * u)) / 2 for a, b in itertools.pairwise(points)]
    )


def test_hysteresis_loop_closes_with_nonlocal_memory() -> None:
    # 002's Stribeck exponent ds = 0.7 has an infinite slope at v = 0, which makes the slow creep
    # at the loop tips chatter by a few tenths of a micrometre (a rate effect, the same at 8 and
    # 32 sub-steps); the memory property is one of the GMS elements, checked here on the preset's
    # elements and levels with a Gaussian exponent.
    changes = {
        **QUIET,
        **NO_VARIATION,
        "friction.positive.shape": 2.0,
        "friction.negative.shape": 2.0,
    }
    axis = LeadScrewAxis(axis_with("hapticmaster-z", "z", changes), seed=0)
    rate = axis.params.cycle_rate
    outer, inner_low = 36.0, -25.0
    # legs: 1 virgin -> +o, 2 +o -> -o, 3 -o -> +o, 4 +o -> -o (a steady descent), 5 -o -> +o,
    # 6 +o -> low, 7 low -> +o (an inner loop), 8 +o -> -o (the descent after the inner loop)
    points = [0.0, outer, -outer, outer, -outer, outer, inner_low, outer, -outer]
    xs, _ = _drive_force(axis, _smooth_ramp(points, 1.0, rate))
    n = int(rate)

    def leg(i: int) -> np.ndarray:
        return xs[(i - 1) * n : i * n]

    span = leg(5)[-1] - leg(4)[-1]
    assert 0.5 * 1.52e-4 < span < 2 * 1.52e-4  # 002: presliding about 1.52e-4 m
    # the outer loop is closed: once off the virgin curve, every cycle returns to the same tips
    assert leg(5)[-1] == pytest.approx(leg(3)[-1], abs=0.01 * span)
    assert leg(8)[-1] == pytest.approx(leg(4)[-1], abs=0.01 * span)
    # the inner loop is a real loop: it leaves the outer branch by a good part of the span ...
    assert leg(5)[-1] - leg(6)[-1] > 0.3 * span
    # ... and closes back on the outer curve at +outer (return-point memory)
    assert leg(7)[-1] == pytest.approx(leg(5)[-1], abs=0.01 * span)
    # non-local memory: past +outer the inner loop is wiped out, and the descent after it
    # retraces the earlier steady descent point by point
    np.testing.assert_allclose(leg(8), leg(4), atol=0.01 * span)


def _steady_friction(axis: LeadScrewAxis, velocity: float) -> float:
    """Mean motor force [N] that holds the axis at a constant velocity [m/s] under a stiff PI
    velocity loop on the true motor velocity, measured after the friction has settled."""
    rate = axis.params.cycle_rate
    axis.place(velocity=velocity)
    mass = axis.chain.total_mass
    kp = mass * 2 * math.pi * 40.0  # 40 Hz velocity bandwidth
    ki = kp * 2 * math.pi * 8.0
    integral = 0.0
    settle = max(0.4, 3e-3 / abs(velocity))  # > 15 presliding lengths of travel
    measure = 0.4
    forces = []
    for k in range(int((settle + measure) * rate)):
        v = axis.truth().motor_velocity
        err = velocity - v
        integral += err / rate
        force = kp * err + ki * integral
        axis.command_torque(force * axis.radius)
        axis.advance(axis.period)
        if k >= settle * rate:
            forces.append(axis.truth().applied_force)
    return float(np.mean(forces))


def _stribeck(v: np.ndarray, fc: float, fs: float, fv: float, vs: float, ds: float) -> np.ndarray:
    return fc + (fs - fc) * np.exp(-(np.abs(v / vs) ** ds)) + fv * v


@pytest.mark.parametrize("side", ["positive", "negative"])
def test_constant_velocity_runs_reproduce_table_5_1(side: str) -> None:
    params = axis_with("hapticmaster-z", "z", {**QUIET, **NO_VARIATION})
    params = replace(params, motor=replace(params.motor, peak_current=1000.0))  # no saturation
    axis = LeadScrewAxis(params, seed=0)
    sign = 1.0 if side == "positive" else -1.0
    speeds = np.geomspace(2e-4, 0.1, 14)
    measured = np.array([sign * _steady_friction(axis, sign * v) for v in speeds])
    fc, fs, fv = TABLE_5_1[side]
    p0 = (0.9 * fc, 1.1 * fs, 0.8 * fv, 3e-3, 1.0)
    fit, _ = curve_fit(_stribeck, speeds, measured, p0=p0, maxfev=20000)
    assert fit[0] == pytest.approx(fc, rel=0.02)
    assert fit[1] == pytest.approx(fs, rel=0.02)
    assert fit[2] == pytest.approx(fv, rel=0.02)


def _lugre_1995_axis(cycle_rate: float, substeps: int) -> LeadScrewAxis:
    """Unit mass on LuGre friction (Canudas de Wit et al. 1995 parameters), pulled through a
    2 N/m spring by a body of 1e9 kg moving at 0.1 m/s: built as a bench axis with lead 2 pi m
    (so the 'rotor' is the 1 kg block) to use the bench's own integration."""
    base = axis_with("hapticmaster-z", "z", {**QUIET, **NO_VARIATION})
    curve = StribeckCurve.symmetric(StribeckParams(1.0, 1.5, 0.4, 1e-3, 2.0))
    friction = FrictionParams("lugre", "screw", curve=curve, lugre=LuGreParams(1e5, math.sqrt(1e5)))
    return LeadScrewAxis(
        replace(
            base,
            cycle_rate=cycle_rate,
            motor=replace(base.motor, rotor_inertia=1.0, viscous=0.0),
            transmission=replace(
                base.transmission,
                lead=2 * math.pi,
                load_mass=1e9,
                coupling_stiffness=2.0,
                coupling_damping=0.0,
                load_viscous=0.0,
                screw_inertia=0.0,
            ),
            friction=friction,
            timing=replace(base.timing, substeps=substeps),
        ),
        seed=0,
    )


def _cycle_features(t: np.ndarray, spring: np.ndarray, t_from: float) -> tuple[float, float, float]:
    """Period [s] and the max/min spring force [N] of the limit cycle after t_from."""
    keep = t >= t_from
    t, f = t[keep], spring[keep]
    peaks = [i for i in range(1, len(f) - 1) if f[i] >= f[i - 1] and f[i] > f[i + 1]]
    period = float(np.mean(np.diff(t[peaks])))
    return period, float(np.max(f)), float(np.min(f))


def test_lugre_stick_slip_matches_radau_reference() -> None:
    duration, rate = 30.0, 1000.0
    axis = _lugre_1995_axis(rate, substeps=10)
    axis.set_state([0.0, 0.0], [0.0, 0.1])
    n = int(duration * rate)
    t = np.arange(1, n + 1) / rate
    spring = np.empty(n)
    for k in range(n):
        axis.advance(axis.period)
        tr = axis.truth()
        spring[k] = 2.0 * (tr.load_position - tr.motor_position)

    s0, s1, s2, fc, fs, vs = 1e5, math.sqrt(1e5), 0.4, 1.0, 1.5, 1e-3

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        x, v, z = y
        g = fc + (fs - fc) * math.exp(-((v / vs) ** 2))
        zdot = v - s0 * abs(v) * z / g
        friction = s0 * z + s1 * zdot + s2 * v
        return [v, (2.0 * (0.1 * _t - x) - friction), zdot]

    ref = solve_ivp(
        rhs, (0.0, duration), [0.0, 0.0, 0.0], method="Radau", t_eval=t, rtol=1e-10, atol=1e-12
    )
    assert ref.success
    ref_spring = 2.0 * (0.1 * t - ref.y[0])
    period, fmax, fmin = _cycle_features(t, spring, 10.0)
    ref_period, ref_max, ref_min = _cycle_features(t, ref_spring, 10.0)
    assert ref_max > 1.3 and ref_period > 1.0  # a real stick-slip cycle (breaks near Fs)
    assert period == pytest.approx(ref_period, rel=0.01)
    assert fmax == pytest.approx(ref_max, rel=0.01)
    assert fmin == pytest.approx(ref_min, rel=0.01)


def _reversal_run(substeps: int) -> dict[str, float]:
    """An 80 N, 1 Hz sine force on the full HapticMaster preset (ripple, latency, position-
    dependent GMS friction): two reversals through stick. Returns its peak values."""
    params = axis_with(
        "hapticmaster-z", "z", {"timing": {"substeps": substeps, "latency": 1e-4, "jitter": 0.0}}
    )
    axis = LeadScrewAxis(params, seed=5)
    rate = params.cycle_rate
    xs, vs, fs = [], [], []
    for k in range(int(2.0 * rate)):
        axis.command_torque(80.0 * math.sin(2 * math.pi * k / rate) * axis.radius)
        axis.advance(axis.period)
        t = axis.truth()
        xs.append(t.motor_position)
        vs.append(t.motor_velocity)
        fs.append(t.friction_force)
    return {
        "x_max": max(xs),
        "x_min": min(xs),
        "v_max": max(vs),
        "v_min": min(vs),
        "f_max": max(fs),
        "f_min": min(fs),
    }


def test_the_presets_substep_is_within_one_percent_of_a_four_times_finer_one() -> None:
    substeps = axis_with("hapticmaster-z", "z", {}).timing.substeps
    assert substeps == 4  # 100 us: what the HapticMaster trials run with
    coarse = _reversal_run(substeps)
    fine = _reversal_run(4 * substeps)
    # each peak against the swing of its signal (the run goes +58 mm and back to about zero)
    for quantity in ("x", "v", "f"):
        swing = fine[f"{quantity}_max"] - fine[f"{quantity}_min"]
        for end in ("max", "min"):
            key = f"{quantity}_{end}"
            assert abs(coarse[key] - fine[key]) < 0.01 * swing, key
