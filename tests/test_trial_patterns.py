"""Each controller cycle records 000's zero-velocity pattern of the reference (P2N, N2P, P2P,
N2N), and ``hil analyze`` reports each zero-velocity region's pattern and peak error: on a
synthetic reference with a stop in each direction and reversals, and on the shipped ball-screw
sine with the sinc compensator (its reversal at t = pi/w and the end)."""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hil.analysis import analyze
from hil.cli.analyze_cmd import analyze_command
from hil.compensation import SincCompensator
from hil.recording import read_recording
from hil.recording.reader import Recording
from hil.reference import ReversalTrajectory, SineReference
from hil.reference.base import Reference, ReferenceSample
from hil.reference.patterns import (
    DEFAULT_EPSILON,
    PatternClassifier,
    VelocityPattern,
    default_epsilon,
)
from hil.trial.controller import pattern_epsilon
from hil.trial.direct import DirectRun, run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.runner import run_trial
from hil.trial.spec import load_trial
from kernel.errors import ModelError

A = 0.05  # m/s^2
V = 0.01  # m/s
RAMP = V / A  # 0.2 s
#: (acceleration [m/s^2], duration [s]) from rest: up, a stop and on (P2P), a reversal (P2N),
#: a stop and on (N2N), a reversal (N2P), a stop at the end (P2N).
PHASES = [
    (A, RAMP), (0.0, 0.2), (-A, RAMP), (0.0, 0.2), (A, RAMP), (0.0, 0.2),
    (-A, 2 * RAMP), (0.0, 0.2), (A, RAMP), (0.0, 0.2), (-A, RAMP), (0.0, 0.2),
    (A, 2 * RAMP), (0.0, 0.2), (-A, RAMP),
]  # fmt: skip
REGIONS = ["P2P", "P2N", "N2N", "N2P", "P2N"]


class Stops(Reference):
    """Constant-acceleration pieces (``PHASES``) from rest at 0 m."""

    def __init__(self) -> None:
        self._starts: list[float] = []
        self._states: list[tuple[float, float, float]] = []  # acceleration, position, velocity
        t = x = v = 0.0
        for acc, length in PHASES:
            self._starts.append(t)
            self._states.append((acc, x, v))
            x += v * length + 0.5 * acc * length * length
            v += acc * length
            t += length
        self._duration = t

    @property
    def duration(self) -> float:
        return self._duration

    def sample(self, t: float) -> ReferenceSample:
        if not 0.0 <= t < self._duration:
            return ReferenceSample(t, self.sample(self._duration - 1e-12).position, 0.0, 0.0)
        k = bisect.bisect_right(self._starts, t) - 1
        acc, x, v = self._states[k]
        d = t - self._starts[k]
        return ReferenceSample(t, x + (v + 0.5 * acc * d) * d, v + acc * d, acc)


def _runs(labels: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of non-empty labels."""
    runs: list[tuple[int, int]] = []
    for k, label in enumerate(labels):
        if label and (k == 0 or not labels[k - 1]):
            runs.append((k, k))
        elif label:
            runs[-1] = (runs[-1][0], k)
    return runs


@pytest.fixture(scope="module")
def stops(tmp_path_factory: pytest.TempPathFactory) -> tuple[Recording, float]:
    """The ball screw without compensation on :class:`Stops`, direct engine; and the epsilon."""
    reference = Stops()
    spec = load_trial("ballscrew-x-pid-none").with_overrides(duration=reference.duration)
    out = tmp_path_factory.mktemp("patterns") / "stops.mcap"
    trial = replace(prepare_trial(spec, output=out), reference=reference)
    run = run_direct(trial, record=True)
    assert run.result.aborted == "" and run.result.cycles == trial.plan.cycles
    return run.recording, pattern_epsilon(trial)


@pytest.fixture(scope="module")
def sine(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, DirectRun]:
    out = tmp_path_factory.mktemp("patterns") / "sinc.mcap"
    run = run_direct(prepare_trial(load_trial("ballscrew-x-pid-sinc"), output=out), record=True)
    return out, run


def test_each_cycle_records_the_pattern_of_its_stop_or_reversal(
    stops: tuple[Recording, float],
) -> None:
    recording, epsilon = stops
    c = recording.cycles
    assert epsilon == DEFAULT_EPSILON  # 2 h a = 5e-5 m/s is less
    v, a, labels = c["ref_velocity"], c["ref_acceleration"], c["pattern"]
    # in a region exactly where |v| <= epsilon, once the stage has moved
    moved = np.cumsum(np.abs(v) > epsilon) > 0
    assert np.array_equal(labels != "", moved & (np.abs(v) <= epsilon))
    runs = _runs(labels)
    assert [str(labels[last]) for _, last in runs] == REGIONS
    for (first, last), final in zip(runs, REGIONS, strict=True):
        seen = [str(x) for x in labels[first : last + 1]]
        if final in ("P2P", "N2N"):
            # the stop keeps its braking label (a = 0 holds it) until the acceleration turns
            braking = "P2N" if final == "P2P" else "N2P"
            turn = seen.index(final)
            assert turn > 0 and set(seen[:turn]) == {braking} and set(seen[turn:]) == {final}
            assert np.all(a[first + turn : last + 1] * VelocityPattern[final].heading > 0)
            assert np.all(a[first : first + turn] * VelocityPattern[final].heading <= 0)
            assert last - first > 0.2 * 2000  # the 0.2 s dwell
        else:
            assert set(seen) == {final}
    # what a classifier of the same epsilon makes of the recorded reference, cycle by cycle
    again = PatternClassifier(epsilon)
    names = [(p.name if (p := again.update(x, y)) else "") for x, y in zip(v, a, strict=True)]
    assert names == list(labels)


def test_the_analysis_reports_each_region_against_the_recorded_columns(
    stops: tuple[Recording, float],
) -> None:
    recording, _ = stops
    c = recording.cycles
    t, error = c["t"], c["error"]
    zero = analyze(recording).zero_velocity
    assert zero.count == len(REGIONS) and [r.pattern for r in zero.each] == REGIONS
    for region, (first, last) in zip(zero.each, _runs(c["pattern"]), strict=True):
        assert (region.start_s, region.end_s) == (t[first], t[last])
        near = (t >= t[first] - 0.1) & (t <= t[last] + 0.1)
        peak = int(np.flatnonzero(near)[np.argmax(np.abs(error[near]))])
        assert region.peak_error_m == abs(error[peak]) and region.t_peak_s == t[peak]
    worst = max(zero.each, key=lambda r: r.peak_error_m or 0.0)
    assert (zero.worst_error_m, zero.worst_pattern) == (worst.peak_error_m, worst.pattern)
    assert zero.worst_error_m is not None and zero.worst_error_m > 1e-6  # the rolling friction


def test_the_sinc_trial_records_the_compensator_s_labels(sine: tuple[Path, DirectRun]) -> None:
    """The sine's reversal at pi/w is P2N, its end (braking from negative, a > 0) N2P; the
    controller labels with the compensator's own epsilon."""
    path, run = sine
    trial = prepare_trial(load_trial("ballscrew-x-pid-sinc"), output=path, force=True)
    compensator = trial.law.compensator
    assert isinstance(compensator, SincCompensator)
    assert pattern_epsilon(trial) == compensator.classifier.epsilon
    c = run.recording.cycles
    assert np.array_equal(c["pattern"], read_recording(path).cycles["pattern"])
    zero = analyze(run.recording).zero_velocity
    assert [r.pattern for r in zero.each] == ["P2N", "N2P"]
    reference = trial.reference
    assert isinstance(reference, SineReference)
    w = reference.angular_frequency
    reversal, end = zero.each
    assert reversal.start_s is not None and reversal.end_s is not None
    assert reversal.start_s < math.pi / w < reversal.end_s
    assert end.end_s == c["t"][-1] and end.start_s is not None
    assert end.start_s < 2 * math.pi / w
    assert reversal.peak_error_m is not None and 1e-6 < reversal.peak_error_m < 10e-6


def test_the_lockstep_engine_records_the_same_patterns(tmp_path: Path) -> None:
    """Over CAN with the emulated drive in its own process, to just past the reversal."""
    spec = load_trial("ballscrew-x-pid-sinc").with_overrides(duration=2.0)
    lockstep = run_trial(spec, output=tmp_path / "lockstep.mcap")
    assert lockstep.aborted == "" and lockstep.cycles == 4000
    on_bus = read_recording(tmp_path / "lockstep.mcap").cycles
    direct = run_direct(prepare_trial(spec, output=tmp_path / "direct.mcap")).recording.cycles
    assert np.array_equal(on_bus["pattern"], direct["pattern"])
    assert set(on_bus["pattern"]) == {"", "P2N"}


def test_hil_analyze_json_carries_the_zero_velocity_regions(sine: tuple[Path, DirectRun]) -> None:
    path, _ = sine
    result = CliRunner().invoke(analyze_command, [str(path), "--json"])
    assert result.exit_code == 0, result.output
    flat = json.loads(result.output)
    assert flat["zero_velocity_count"] == 2 and flat["zero_velocity_window_s"] == 0.1
    assert flat["worst_zero_velocity_pattern"] in ("P2N", "N2P")
    assert flat["worst_zero_velocity_error_m"] == max(
        r["peak_error_m"] for r in flat["zero_velocity_regions"]
    )
    assert [r["pattern"] for r in flat["zero_velocity_regions"]] == ["P2N", "N2P"]
    text = CliRunner().invoke(analyze_command, [str(path)])
    assert "zero velocity       2 regions ±0.1 s: P2N " in text.output


def test_the_default_epsilon_exceeds_two_cycles_of_velocity_change() -> None:
    h = 1.0 / 2000.0
    assert default_epsilon(Stops(), h) == DEFAULT_EPSILON
    steep = SineReference(amplitude=0.01, peak_velocity=1.0, cycles=1)  # 100 m/s^2
    assert default_epsilon(steep, h) == pytest.approx(2 * h * 100.0)
    assert default_epsilon(ReversalTrajectory(acceleration=0.5), h) == pytest.approx(2 * h * 0.5)
    with pytest.raises(ModelError, match="cycle h"):
        default_epsilon(steep, 0.0)


@pytest.mark.parametrize(
    "reference",
    [Stops(), SineReference(amplitude=0.01, peak_velocity=0.02, cycles=1.5),
     ReversalTrajectory(cycles=1)],
    ids=["sampled", "sine", "reversal"],
)  # fmt: skip
def test_the_largest_acceleration_of_a_reference(reference: Reference) -> None:
    h = 1e-3
    samples = [reference.sample(k * h).acceleration for k in range(round(reference.duration / h))]
    assert reference.largest_acceleration(h) == pytest.approx(max(map(abs, samples)))
