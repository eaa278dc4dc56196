"""The stops reference: 000's non-reversal patterns P2P and N2N, exact and smooth."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hil.reference import StopsReference
from hil.reference.base import Reference
from hil.reference.patterns import PatternClassifier, VelocityPattern
from kernel.errors import ConfigError

RATE = 2000.0  # Hz, 000's 0.5 ms cycle

CASES = [
    # direction, peak velocity [m/s], acceleration [m/s^2], dwell [s], stops
    ("positive", 1.0 / 60.0, 0.5, 0.0, 1),
    ("positive", 1.0 / 12.0, 2.0, 0.2, 3),
    ("negative", 1.0 / 60.0, 0.2, 0.1, 2),
    ("negative", 1.0 / 12.0, 0.5, 0.0, 2),
]


def _grid(ref: Reference, rate: float = RATE) -> tuple[np.ndarray, ...]:
    t = np.arange(0.0, ref.duration + 0.5 / rate, 1.0 / rate)
    s = [ref.sample(float(x)) for x in t]
    x = np.array([p.position for p in s])
    v = np.array([p.velocity for p in s])
    a = np.array([p.acceleration for p in s])
    return t, x, v, a


def _central(ref: Reference, t: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    lo = [ref.sample(float(x) - h) for x in t]
    hi = [ref.sample(float(x) + h) for x in t]
    dx = np.array([(b.position - a.position) / (2 * h) for a, b in zip(lo, hi, strict=True)])
    dv = np.array([(b.velocity - a.velocity) / (2 * h) for a, b in zip(lo, hi, strict=True)])
    return dx, dv


@pytest.mark.parametrize("direction, v, acc, dwell, stops", CASES)
def test_derivatives_agree_over_the_whole_duration(
    direction: str, v: float, acc: float, dwell: float, stops: int
) -> None:
    ref = StopsReference(v, acc, direction=direction, dwell=dwell, stops=stops, offset=0.003)
    t, _, vel, a = _grid(ref)
    inside = t[(t > 1e-4) & (t < ref.duration - 1e-4)]
    dx, dv = _central(ref, inside, 1e-5)  # h = 1e-5 s
    mask = (t > 1e-4) & (t < ref.duration - 1e-4)
    # the truncation of a central difference, h^2/6 times the largest jerk (pi a / T) or snap
    # (2 pi^2 a / T^2) of a bump of T = 2 v / a, and a margin for rounding
    ramp = 2 * v / acc
    jerk, snap = np.pi * acc / ramp, 2 * np.pi**2 * acc / ramp**2
    assert np.max(np.abs(dx - vel[mask])) < 1e-10 / 6 * jerk * 1.01 + 1e-12  # m/s
    assert np.max(np.abs(dv - a[mask])) < 1e-10 / 6 * snap * 1.01 + 1e-10  # m/s^2


@pytest.mark.parametrize("direction, v, acc, dwell, stops", CASES)
def test_bounds_and_direction(
    direction: str, v: float, acc: float, dwell: float, stops: int
) -> None:
    ref = StopsReference(v, acc, direction=direction, dwell=dwell, stops=stops)
    _, x, vel, a = _grid(ref, rate=20000.0)
    sign = 1.0 if direction == "positive" else -1.0
    assert np.max(np.abs(vel)) == v  # the cruise is at the peak, nothing beyond it
    assert np.max(np.abs(a)) <= acc
    assert np.max(np.abs(a)) == pytest.approx(acc, rel=1e-4)  # the middle of a bump
    assert np.all(sign * vel >= 0.0)  # never the other way
    assert np.all(np.diff(sign * x) >= 0.0)
    assert np.all(vel[a * sign > 0] * sign < v)  # accelerating only below the peak


@pytest.mark.parametrize("direction, v, acc, dwell, stops", CASES)
def test_timing_distances_and_continuity(
    direction: str, v: float, acc: float, dwell: float, stops: int
) -> None:
    ref = StopsReference(v, acc, direction=direction, dwell=dwell, stops=stops, offset=-0.01)
    ramp = 2 * v / acc
    assert ref.ramp_time == pytest.approx(ramp)
    assert ref.run_distance == pytest.approx(max(0.01, 2 * v * v / acc))
    assert ref.duration == pytest.approx((stops + 1) * (2 * ramp + ref.cruise) + stops * dwell)
    sign = 1 if direction == "positive" else -1
    assert ref.end_position == pytest.approx(-0.01 + sign * (stops + 1) * ref.run_distance)
    for prev, nxt in itertools.pairwise(ref.segments):
        assert nxt.start == pytest.approx(prev.end, abs=1e-15)
        end = prev.evaluate(prev.duration)
        start = nxt.evaluate(0.0)
        assert end[0] == pytest.approx(start[0], abs=1e-15)  # m
        assert end[1] == pytest.approx(start[1], abs=1e-15)  # m/s
        assert abs(end[2]) < 1e-14 and start[2] == 0.0  # m/s^2: bumps end at zero
        d = 1e-9
        before, after = ref.sample(nxt.start - d), ref.sample(nxt.start + d)
        assert after.position - before.position == pytest.approx(2 * d * start[1], abs=1e-15)
        assert abs(after.velocity - before.velocity) <= 2 * d * acc
    rest = ref.sample(-0.5)
    assert (rest.position, rest.velocity, rest.acceleration) == (-0.01, 0.0, 0.0)
    end = ref.sample(ref.duration + 0.5)
    assert (end.position, end.velocity, end.acceleration) == (ref.end_position, 0.0, 0.0)
    assert ref.sample(ref.duration - 1e-9).position == pytest.approx(ref.end_position, abs=1e-15)


@pytest.mark.parametrize("direction, v, acc, dwell, stops", CASES)
def test_stops_reach_zero_exactly(
    direction: str, v: float, acc: float, dwell: float, stops: int
) -> None:
    ref = StopsReference(v, acc, direction=direction, dwell=dwell, stops=stops)
    sign = 1 if direction == "positive" else -1
    assert ref.stops == stops
    ramp = 2 * v / acc
    for k, event in enumerate(ref.zero_velocity):
        assert (event.origin, event.heading, event.reversal) == (sign, sign, False)
        assert event.start == pytest.approx((k + 1) * (2 * ramp + ref.cruise) + k * dwell)
        assert event.end - event.start == pytest.approx(dwell)
        position = ref.sample(event.start).position
        assert position == pytest.approx(sign * (k + 1) * ref.run_distance, abs=1e-15)
        for t in np.linspace(event.start, event.end, 11):
            p = ref.sample(float(t))
            assert (p.velocity, p.acceleration, p.position) == (0.0, 0.0, position)


def test_default_cruise_makes_a_10_mm_run() -> None:
    ref = StopsReference(1.0 / 60.0, 0.5)  # 1 m/min: the ramps cover 1.1 mm
    assert ref.cruise == pytest.approx((0.01 - 2 * (1 / 60) ** 2 / 0.5) * 60)
    assert ref.run_distance == pytest.approx(0.01)
    fast = StopsReference(1.0 / 12.0, 0.5)  # 5 m/min: the ramps alone cover 27.8 mm
    assert fast.cruise == 0.0 and fast.run_distance == pytest.approx(2 * (1 / 12) ** 2 / 0.5)
    given = StopsReference(0.01, 1.0, cruise=0.25)
    assert given.run_distance == pytest.approx(2e-4 + 0.0025)


def _regions(ref: Reference, epsilon: float) -> list[list[tuple[float, VelocityPattern]]]:
    """The runs of labelled samples (the zero-velocity regions) at 2000 Hz."""
    classifier = PatternClassifier(epsilon)
    regions: list[list[tuple[float, VelocityPattern]]] = []
    previous = None
    t, _, v, a = _grid(ref)
    for tk, vk, ak in zip(t, v, a, strict=True):
        label = classifier.update(float(vk), float(ak))
        if label is not None:
            if previous is None:
                regions.append([])
            regions[-1].append((float(tk), label))
        previous = label
    return regions


@pytest.mark.parametrize("direction, v, acc, dwell, stops", CASES)
def test_the_classifier_labels_the_stops(
    direction: str, v: float, acc: float, dwell: float, stops: int
) -> None:
    # patterns.py: a stop keeps its braking label (P2N from positive) until the acceleration
    # turns positive, then P2P; mirrored, N2P then N2N. The final stop at rest keeps P2N / N2P.
    ref = StopsReference(v, acc, direction=direction, dwell=dwell, stops=stops)
    epsilon = 2.0 * acc / RATE  # larger than a sample's velocity change
    braking, leaving = (
        (VelocityPattern.P2N, VelocityPattern.P2P)
        if direction == "positive"
        else (VelocityPattern.N2P, VelocityPattern.N2N)
    )
    regions = _regions(ref, epsilon)
    assert len(regions) == stops + 1  # the start from rest has no pattern
    for region, event in zip(regions, ref.zero_velocity, strict=False):
        labels = [label for _, label in region]
        first_leaving = labels.index(leaving)
        assert first_leaving > 0 and labels[:first_leaving] == [braking] * first_leaving
        assert labels[first_leaving:] == [leaving] * (len(labels) - first_leaving)
        assert region[first_leaving - 1][0] <= event.end < region[first_leaving][0]
        assert region[0][0] < event.start
    assert {label for _, label in regions[-1]} == {braking}


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"peak_velocity": 0.0}, "peak_velocity"),
        ({"acceleration": -1.0}, "acceleration"),
        ({"direction": "up"}, "direction"),
        ({"cruise": -0.1}, "cruise"),
        ({"dwell": float("inf")}, "dwell"),
        ({"stops": 0}, "stops"),
        ({"offset": float("nan")}, "offset"),
    ],
)
def test_bad_arguments(kwargs: dict[str, object], key: str) -> None:
    args: dict[str, object] = {"peak_velocity": 0.01, "acceleration": 1.0, **kwargs}
    with pytest.raises(ConfigError) as info:
        StopsReference(**args)  # type: ignore[arg-type]
    assert (info.value.source, info.value.key) == ("StopsReference", key)


def test_the_constant_shape_is_a_trapezoidal_velocity() -> None:
    """shape = "constant": ramps at +-a (T = v / a), so the acceleration steps from -a to +a
    at a stop without dwell; x is the exact integral of v."""
    v, a = 0.0166667, 0.694444
    ref = StopsReference(v, a, shape="constant")
    assert ref.ramp_time == pytest.approx(v / a)
    (stop,) = ref.zero_velocity
    before, after = ref.sample(stop.start - 1e-4), ref.sample(stop.end + 1e-4)
    assert before.acceleration == pytest.approx(-a) and after.acceleration == pytest.approx(a)
    assert before.velocity == pytest.approx(a * 1e-4) and after.velocity == pytest.approx(a * 1e-4)
    assert ref.sample(stop.start).velocity == 0.0
    t = np.linspace(0.0, ref.duration, 20001)
    x = np.array([ref.sample(float(s)).position for s in t])
    vel = np.array([ref.sample(float(s)).velocity for s in t])
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * np.diff(t))])
    assert np.abs(x - integral).max() < 1e-8  # the trapezoid rule is exact but at the kinks
    assert ref.run_distance == pytest.approx(v * v / a + v * ref.cruise)
    assert abs(ref.end_position - 2 * ref.run_distance) < 1e-12
    with pytest.raises(ConfigError, match="shape"):
        StopsReference(v, a, shape="square")
