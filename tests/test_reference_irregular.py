"""The irregular reference: seeded, smooth, bounded, with reversals and stops (000 fig. 15)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hil.reference import IrregularReference
from hil.reference.irregular import minimum_duration
from hil.reference.patterns import PatternClassifier, VelocityPattern
from kernel.errors import ConfigError

RATE = 2000.0  # Hz
V = 1.0 / 60.0  # m/s, 000's 1 m/min
ACC = 0.5  # m/s^2


def _grid(ref: IrregularReference, rate: float = RATE) -> tuple[np.ndarray, ...]:
    t = np.arange(0.0, ref.duration + 0.5 / rate, 1.0 / rate)
    s = [ref.sample(float(x)) for x in t]
    return (
        t,
        np.array([p.position for p in s]),
        np.array([p.velocity for p in s]),
        np.array([p.acceleration for p in s]),
    )


def _sign_changes(v: np.ndarray) -> tuple[int, int]:
    """(reversals, stops in the same direction) read from the sampled velocity's signs: a stop
    is a run of exact zeros between two runs of the same sign."""
    signs = np.sign(v)
    runs = [int(signs[0])] + [int(s) for p, s in itertools.pairwise(signs) if s != p]
    reversals = stops = 0
    last, paused = 0, False
    for s in runs:
        if s == 0:
            paused = last != 0
            continue
        if last != 0:
            if s != last:
                reversals += 1
            elif paused:
                stops += 1
        last, paused = s, False
    return reversals, stops


@pytest.mark.parametrize("seed", [0, 1, 7, 12345])
def test_derivatives_agree_over_the_whole_duration(seed: int) -> None:
    ref = IrregularReference(6.0, V, ACC, seed=seed, offset=0.02)
    t, _, v, a = _grid(ref)
    h = 1e-5
    inside = (t > h) & (t < ref.duration - h)
    lo = [ref.sample(float(x) - h) for x in t[inside]]
    hi = [ref.sample(float(x) + h) for x in t[inside]]
    dx = np.array([(q.position - p.position) / (2 * h) for p, q in zip(lo, hi, strict=True)])
    dv = np.array([(q.velocity - p.velocity) / (2 * h) for p, q in zip(lo, hi, strict=True)])
    # h^2/6 times the largest jerk (pi |A| / T) or snap (2 pi^2 |A| / T^2) of the bumps
    shortest = min(s.duration for s in ref.segments if s.peak_acceleration != 0.0)
    jerk = np.pi * ACC / shortest
    snap = 2 * np.pi**2 * ACC / shortest**2
    assert np.max(np.abs(dx - v[inside])) < h * h / 6 * jerk * 1.01 + 1e-12  # m/s
    assert np.max(np.abs(dv - a[inside])) < h * h / 6 * snap * 1.01 + 1e-9  # m/s^2


@pytest.mark.parametrize("seed", range(20))
def test_bounded_smooth_and_both_patterns(seed: int) -> None:
    ref = IrregularReference(5.0, V, ACC, seed=seed, min_hold=0.02, max_hold=0.3)
    assert ref.duration == 5.0
    _, _, v, a = _grid(ref, rate=10000.0)
    assert np.max(np.abs(v)) <= V
    assert np.max(np.abs(a)) <= ACC
    reversals, stops = _sign_changes(v)
    assert reversals >= 1 and stops >= 1
    events = ref.zero_velocity
    assert reversals == sum(e.reversal for e in events)
    assert stops == sum(not e.reversal for e in events)
    for prev, nxt in itertools.pairwise(ref.segments):
        end, start = prev.evaluate(prev.duration), nxt.evaluate(0.0)
        assert nxt.start == pytest.approx(prev.end, abs=1e-14)
        assert end[0] == pytest.approx(start[0], abs=1e-15)  # m
        assert end[1] == pytest.approx(start[1], abs=1e-15)  # m/s
        assert abs(end[2]) < 1e-14 and start[2] == 0.0  # m/s^2
        assert abs(nxt.peak_acceleration) <= ACC
        assert max(abs(nxt.velocity), abs(nxt.end_velocity)) <= V
    for k, event in enumerate(events):
        mid = ref.sample(0.5 * (event.start + event.end))
        assert abs(mid.velocity) < 1e-15
        if event.end > event.start:  # a stop or a reversal over a stop: at rest exactly
            assert (mid.velocity, mid.acceleration) == (0.0, 0.0)
        if k:
            assert event.start > events[k - 1].end


def test_reproducible_for_a_seed_and_different_between_seeds() -> None:
    def positions(seed: int) -> np.ndarray:
        return _grid(IrregularReference(4.0, V, ACC, seed=seed))[1]

    assert np.array_equal(positions(3), positions(3))
    assert not np.allclose(positions(3), positions(4), atol=1e-5)
    assert IrregularReference(4.0, V, ACC, seed=3).segments == (
        IrregularReference(4.0, V, ACC, seed=3, offset=0.0).segments
    )


def test_starts_and_ends_at_rest() -> None:
    ref = IrregularReference(3.0, V, ACC, seed=5, offset=-0.004)
    first = ref.segments[0]
    assert (first.start, first.position, first.velocity) == (0.0, -0.004, 0.0)
    assert ref.segments[-1].end_velocity == 0.0
    before, after = ref.sample(-1.0), ref.sample(ref.duration + 1.0)
    assert (before.position, before.velocity, before.acceleration) == (-0.004, 0.0, 0.0)
    assert (after.position, after.velocity, after.acceleration) == (ref.end_position, 0.0, 0.0)
    last = ref.sample(ref.duration - 1e-6)
    assert last.velocity == pytest.approx(0.0, abs=1e-12)
    assert last.position == pytest.approx(ref.end_position, abs=1e-15)


@pytest.mark.parametrize("seed", range(30))
def test_the_shortest_duration_holds_both_patterns(seed: int) -> None:
    shortest = minimum_duration(V, ACC, 0.5)
    assert shortest == pytest.approx(22 * V / ACC + 2.0)
    ref = IrregularReference(shortest, V, ACC, seed=seed)
    kinds = {e.reversal for e in ref.zero_velocity}
    assert kinds == {True, False}
    assert ref.segments[-1].end <= shortest + 1e-12


def test_classifier_labels_each_region_as_its_event() -> None:
    # patterns.py labels a region by where the motion came from and the acceleration sign, so
    # a region is left with the event's pattern; the final stop at rest keeps its braking label
    ref = IrregularReference(8.0, V, ACC, seed=2)
    epsilon = 2.0 * ACC / RATE
    classifier = PatternClassifier(epsilon)
    regions: list[list[VelocityPattern]] = []
    previous = None
    _, _, v, a = _grid(ref)
    for vk, ak in zip(v, a, strict=True):
        label = classifier.update(float(vk), float(ak))
        if label is not None:
            if previous is None:
                regions.append([])
            regions[-1].append(label)
        previous = label
    events = ref.zero_velocity
    assert len(regions) == len(events) + 1
    expected = [VelocityPattern((e.origin, e.heading)) for e in events]
    assert [region[-1] for region in regions[:-1]] == expected
    assert {VelocityPattern.P2P, VelocityPattern.N2N} & set(expected)
    assert {VelocityPattern.P2N, VelocityPattern.N2P} & set(expected)


@pytest.mark.parametrize(
    "kwargs, key, fragment",
    [
        ({"duration": 1.0}, "duration", ">= 22 peak_velocity/acceleration + 4 max_hold"),
        ({"peak_velocity": -1.0}, "peak_velocity", "(0, inf) m/s"),
        ({"acceleration": 0.0}, "acceleration", "(0, inf) m/s^2"),
        ({"seed": -1}, "seed", "an integer in [0, inf)"),
        ({"seed": 1.5}, "seed", "an integer"),
        ({"min_hold": -0.1}, "min_hold", "[0, inf) s"),
        ({"max_hold": 0.0}, "max_hold", "(0, inf) s"),
        ({"min_hold": 0.4, "max_hold": 0.3}, "max_hold", ">= min_hold = 0.4 s"),
        ({"offset": float("inf")}, "offset", "m"),
    ],
)
def test_bad_arguments(kwargs: dict[str, object], key: str, fragment: str) -> None:
    args: dict[str, object] = {"duration": 10.0, "peak_velocity": V, "acceleration": ACC, **kwargs}
    with pytest.raises(ConfigError) as info:
        IrregularReference(**args)  # type: ignore[arg-type]
    assert (info.value.source, info.value.key) == ("IrregularReference", key)
    assert fragment in info.value.expected
