"""000's control structure for the ball-screw stage: PTC feedforward (perfect tracking at every
reference period on the nominal plant), a PID designed for a 20 Hz closed-loop bandwidth, and
the whole loop on the emulated stage (reversal-dominated errors that grow with the feed)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from hil.control.design import closed_loop_bandwidth, pid_for_bandwidth
from hil.control.factory import build_controller
from hil.control.ptc import PerfectTracking
from hil.control.rigid_body import RigidBody
from hil.reference.sine import SineReference
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.spec import load_trial
from kernel.errors import ConfigError

R = 0.012 / (2.0 * math.pi)  # m/rad, 000 Table 1
MASS = (9.00e-3 + 2.73 * R * R) / (R * R)  # kg: (J_r + M_t R^2) / R^2
VISCOUS = (6.35e-2 + 1.00e4 * R * R) / (R * R)  # N s/m: (B_r + C_t R^2) / R^2
H = 0.5e-3  # s: 000's control period T_u


def test_the_nominal_plant_at_the_nut_is_000s_table_1() -> None:
    spec = load_trial("ballscrew-x-1mpm-none")
    assert spec.feedforward_mass == pytest.approx(MASS, rel=1e-6)
    assert spec.feedforward_viscous == pytest.approx(VISCOUS, rel=1e-6)
    assert spec.controller["mass"] == spec.feedforward_mass


def test_the_rigid_body_zoh_equals_scipys_discretization() -> None:
    for viscous in (VISCOUS, 0.0, 1e-9):
        a, b = RigidBody(MASS, viscous).zoh(H)
        continuous = (
            np.array([[0.0, 1.0], [0.0, -viscous / MASS]]),
            np.array([[0.0], [1.0 / MASS]]),
            np.array([[1.0, 0.0]]),
            np.array([[0.0]]),
        )
        ad, bd, *_ = signal.cont2discrete(continuous, H, method="zoh")
        np.testing.assert_allclose(np.array(a), ad, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(np.array(b), bd.ravel(), rtol=1e-9, atol=1e-20)


@pytest.mark.parametrize("peak_velocity", [1.0 / 60.0, 5.0 / 60.0])
def test_ptc_tracks_the_sine_perfectly_at_every_reference_period(peak_velocity: float) -> None:
    """On the nominal plant (no friction, no flaws, no noise), simulated by scipy's own
    solver with the PTC's held forces: the error at every T_r = 1 ms is below 1e-9 m."""
    reference = SineReference(0.01, peak_velocity, cycles=1)
    ptc = PerfectTracking(reference, RigidBody(MASS, VISCOUS), H)
    steps = round(reference.duration / H) + 4
    forces = np.array([ptc.step()[0] for _ in range(steps)])
    plant = signal.StateSpace([[0, 1], [0, -VISCOUS / MASS]], [[0], [1 / MASS]], [[1, 0]], [[0]])
    t = np.arange(steps + 1) * H
    _, position, _ = signal.lsim(plant, np.append(forces, forces[-1]), t, X0=[0, 0], interp=False)
    wanted = np.array([reference.sample(k * H).position for k in range(steps + 1)])
    at_tr = np.abs(position - wanted)[::2]
    assert at_tr.max() < 1e-9
    assert np.abs(position - wanted).max() > 1e-3 * at_tr.max()  # between them: the plant's own
    # the feedforward is the inverse of P_n: the force of the reference's motion, on average
    v = np.array([reference.sample(k * H).velocity for k in range(steps)])
    a = np.array([reference.sample(k * H).acceleration for k in range(steps)])
    model = MASS * a + VISCOUS * v
    assert np.abs(forces - model)[10:-10].max() < 0.05 * np.abs(model).max()


def test_ptc_needs_two_inputs_per_reference_period() -> None:
    with pytest.raises(ConfigError, match="ratio"):
        PerfectTracking(SineReference(0.01, 0.01, cycles=1), RigidBody(MASS, VISCOUS), H, ratio=3)


def test_the_pid_for_20_hz_has_its_closed_loop_minus_3_db_at_20_hz() -> None:
    """From the loop's frequency response computed by scipy (the PID's discrete transfer
    function and scipy's ZOH plant), not by the design's own code."""
    pid = build_controller(
        "pid-bandwidth", {"bandwidth_hz": 20.0, "mass": MASS, "viscous": VISCOUS}, H, "t.toml"
    )
    num, den = pid.discrete_tf()
    plant = signal.cont2discrete(([1.0], [MASS, VISCOUS, 0.0]), H, method="zoh")
    plant_num, plant_den = np.ravel(plant[0]), np.ravel(plant[1])
    loop_num = np.polymul(num, plant_num)
    loop_den = np.polymul(den, plant_den)
    closed = signal.TransferFunction(loop_num, np.polyadd(loop_den, loop_num), dt=H)
    f = np.linspace(1.0, 60.0, 5901)
    _, response = signal.dfreqresp(closed, 2 * np.pi * f * H)
    gain_db = 20 * np.log10(np.abs(response))
    first_below = f[np.nonzero(gain_db < -3.0103)[0][0]]
    assert 18.0 <= first_below <= 22.0
    assert first_below == pytest.approx(20.0, abs=0.02)
    assert gain_db[f <= 5.0].max() < 6.0  # a moderate peak below the bandwidth, no resonance
    assert closed_loop_bandwidth(pid, RigidBody(MASS, VISCOUS)) == pytest.approx(20.0, rel=1e-6)


def test_other_bandwidths_and_the_limits() -> None:
    plant = RigidBody(MASS, VISCOUS)
    for hz in (5.0, 50.0):
        gains = pid_for_bandwidth(plant, hz, H)
        assert closed_loop_bandwidth(gains.controller(H), plant) == pytest.approx(hz, rel=1e-6)
    with pytest.raises(ConfigError, match="bandwidth_hz"):
        pid_for_bandwidth(plant, 600.0, H)


def _errors(trial: str, tmp_path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    run = run_direct(prepare_trial(load_trial(trial), output=tmp_path / f"{trial}.mcap"))
    assert run.result.aborted == "" and run.result.cycles == run.result.planned_cycles
    c = run.recording.cycles
    assert np.all(c["u_sent"] == c["u_total"])  # the amplifier never saturates
    return c["t"], c["error"], c["ref_velocity"]


def test_on_the_emulated_stage_the_error_is_at_the_reversals_and_grows_with_the_feed(
    tmp_path: Path,
) -> None:
    """000's structure without friction compensation: the largest error comes at the velocity
    reversal (the rolling friction's full swing, 2 A0; the 20 Hz loop then takes tens of
    milliseconds to settle), the way up to it is a fraction of that; and it is larger at
    5 m/min than at 1 m/min, as 000 reports (4.2 and 8.2 um)."""
    peaks = {}
    for feed in ("1mpm", "5mpm"):
        t, error, v = _errors(f"ballscrew-x-{feed}-none", tmp_path)
        reversal = t[np.nonzero(np.diff(np.sign(v[1:])))[0][0] + 1]  # the one mid-trial
        at_reversal = np.abs(t - reversal) < 0.1  # s, the analysis's reversal window
        peaks[feed] = float(np.abs(error).max())
        assert np.abs(error[at_reversal]).max() == peaks[feed]
        # the way up to the reversal, the start's transient over: a fraction of its peak
        cruising = (t > 0.15) & (t < reversal - 0.1)
        assert np.abs(error[cruising]).max() < 0.2 * peaks[feed]
    assert peaks["5mpm"] > peaks["1mpm"]


def test_hil_reproduce_ballscrew_prints_the_document_beside_ours_as_json(tmp_path: Path) -> None:
    """The six trials of 000 section 4 on the direct engine: one JSON object with our and 000's
    figures in SI under the same keys, equal to the recordings' own, and the checks; the
    statements that hold here (the figures' and the factors' agreement is in the README)."""
    import json

    from click.testing import CliRunner

    from hil.cli.main import cli
    from hil.recording import read_recording

    args = ["reproduce", "ballscrew", "--engine", "direct", "--jobs", "2", "--json"]
    result = CliRunner().invoke(cli, [*args, "--out", str(tmp_path)])
    assert result.exit_code == 1  # statements fail (see the README): the status says so
    report = json.loads(result.stdout)
    assert report["matrix"] == "ballscrew" and len(report["rows"]) == 6
    for row in report["rows"]:
        key = (
            "p2p_position_error_m"
            if row["experiment"].startswith("P2P")
            else "peak_position_error_m"
        )
        assert set(row["document"]) == {key} and row[key] is not None
        cycles = read_recording(tmp_path / f"{row['trial']}.mcap").cycles
        if key == "peak_position_error_m":
            assert row[key] == float(np.abs(cycles["error"]).max())
    document = {r["trial"]: r["document"] for r in report["rows"]}
    assert document["ballscrew-x-1mpm-none"]["peak_position_error_m"] == pytest.approx(4.2e-6)
    assert document["ballscrew-x-p2p-sinc"]["p2p_position_error_m"] == pytest.approx(1.55e-6)
    checks = report["checks"]
    assert len(checks) == 10
    grows = [s for s in checks if s.startswith("without compensation the error grows")]
    assert len(grows) == 1 and checks[grows[0]]
    fast = [s for s in checks if s.startswith("sine 5 m/min: sinc improves")]
    assert len(fast) == 1 and checks[fast[0]]


def test_a_derivative_filter_that_leaves_the_loop_unstable_is_refused() -> None:
    """|T| alone can show 20 Hz on an unstable loop: the design checks the closed-loop poles."""
    from hil.control.design import closed_loop_poles, is_stable

    plant = RigidBody(MASS, VISCOUS)
    gains = pid_for_bandwidth(plant, 20.0, H)
    assert np.abs(closed_loop_poles(gains.controller(H), plant)).max() < 1.0
    with pytest.raises(ConfigError, match="stable"):
        pid_for_bandwidth(plant, 20.0, H, derivative_filter_hz=2.0)
    # the same gains behind a 2 Hz derivative filter: a pole outside the unit circle
    low_filter = type(gains)(gains.kp, gains.ki, gains.kd, 2.0, gains.pole_rad_per_s)
    assert not is_stable(low_filter.controller(H), plant)


def test_the_sinc_compensator_switches_whatever_the_reversals_phase_to_the_samples(
    tmp_path: Path,
) -> None:
    """At 5 m/min the reference's velocity changes by 3.5e-4 m/s a cycle, more than the sinc
    preset's 1e-4 m/s region: the classifier takes at least the reference's own half-width
    (two cycles' change), so a reversal that falls between samples is still seen. The sine's
    amplitude changed by 0.07 % moves the reversal off the sample it happens to hit."""
    from dataclasses import replace

    peaks = {}
    for kind in ("none", "sinc"):
        spec = load_trial(f"ballscrew-x-5mpm-{kind}")
        spec = replace(spec, reference={**spec.reference, "amplitude": 0.0100069})
        run = run_direct(prepare_trial(spec, output=tmp_path / f"{kind}.mcap"))
        peaks[kind] = float(np.abs(run.recording.cycles["error"]).max())
        patterns = set(run.recording.cycles["pattern"].tolist())
        assert {"P2N", "N2P"} <= patterns
    assert peaks["sinc"] < peaks["none"] / 3.0


def test_the_dob_is_given_the_force_that_acted() -> None:
    """A command beyond the drive's limit: the observer sees the limited force, not the rest."""
    from hil.control.dob import DisturbanceObserver
    from hil.control.law import ControlLaw
    from hil.control.pid import PD
    from hil.reference.base import ReferenceSample

    def dob_inputs(limit: float) -> float:
        dob = DisturbanceObserver(80.0, H, MASS)
        law = ControlLaw(PD(1e9, 0.0, 100.0, h=H), H, extra_terms=[dob], force_limit=limit)
        at_rest = ReferenceSample(0.0, 1.0, 0.0, 0.0)  # 1 m away: a huge command
        for _ in range(200):
            law.step(at_rest, 0.0, 0.0)
        return dob.estimate

    assert dob_inputs(5000.0) == pytest.approx(5000.0, rel=1e-6)
    assert dob_inputs(math.inf) > 1e8
