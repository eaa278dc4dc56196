"""The merged GMSFriction against the two classes it replaced, kept here as references.

Until the merge, ``friction/gms.py`` had ``GMSFriction`` (one element set) and
``DirectionalGMSFriction`` (one set per direction, 002 section 8.2). Their ``step`` code is
copied below unchanged (only the attributes are set up from plain lists) as the PRE-MERGE
REFERENCE. One set must give the old one-set model's numbers bit for bit (the emulator's ground
truth and the reproduced tables rest on them); two sets the old directional model's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from friction import GMSElementParams, GMSFriction, StribeckCurve
from tests.test_friction_gms import ALPHA, ALPHA_NEG, CURVE, K_NEG, W_NEG, C, K, W

_EXP = math.exp


class PreMergeGMS:
    """PRE-MERGE REFERENCE: the one-set ``GMSFriction.step`` before the merge, verbatim."""

    def __init__(
        self, curve: StribeckCurve, k: list[float], alpha: list[float], c: float, sigma1: float
    ) -> None:
        self._n = len(k)
        self._k = list(k)
        self._alpha = list(alpha)
        self._inv_k_total = 1.0 / math.fsum(self._k)
        self._attraction = float(c)
        self._sigma1 = float(sigma1)
        self._g = curve.g
        self._vpos = curve.positive.viscous
        self._vneg = curve.negative.viscous
        self._f = [0.0] * self._n
        self._stuck = [True] * self._n
        self._dir = 0.0

    def step(self, velocity: float, dt: float) -> float:
        f = self._f
        stuck = self._stuck
        n = self._n
        if velocity == 0.0:
            if self._dir != 0.0:
                for i in range(n):
                    stuck[i] = True
                self._dir = 0.0
            total0 = 0.0
            for fi in f:
                total0 += fi
            return total0
        if velocity > 0.0:
            s = 1.0
            viscous = self._vpos * velocity
        else:
            s = -1.0
            viscous = self._vneg * velocity
        if s != self._dir:
            for i in range(n):
                stuck[i] = True
            self._dir = s
        g = self._g(velocity)
        rate = self._attraction / g
        decay = _EXP(-rate * dt)
        dx = s * velocity * dt  # travelled distance |v| dt [m]
        k = self._k
        alpha = self._alpha
        total = 0.0
        dsum = 0.0
        for i in range(n):
            fi = f[i]
            lim = alpha[i] * g
            if stuck[i]:
                room = lim - s * fi
                ki = k[i]
                if ki * dx < room:
                    fi += s * ki * dx
                    dsum += ki * velocity
                elif room > 0.0:
                    fi = s * lim  # reaches its level inside the step and stays there
                    stuck[i] = False
                else:
                    stuck[i] = False  # already beyond its level: exponential attraction
                    target = s * lim
                    fi = target + (fi - target) * decay
                    dsum += rate * (target - fi)
            else:
                target = s * lim
                fi = target + (fi - target) * decay
                dsum += rate * (target - fi)
            f[i] = fi
            total += fi
        return total + self._sigma1 * dsum * self._inv_k_total + viscous

    def state(self) -> tuple[float, ...]:
        return (*self._f, *(0.0 if st else 1.0 for st in self._stuck))


class PreMergeDirectionalGMS:
    """PRE-MERGE REFERENCE: ``DirectionalGMSFriction.step`` before the merge, verbatim."""

    def __init__(
        self,
        curve: StribeckCurve,
        k_pos: list[float],
        a_pos: list[float],
        k_neg: list[float],
        a_neg: list[float],
        c: float,
        sigma1: float,
    ) -> None:
        self._n = len(k_pos)
        self._kpos = list(k_pos)
        self._kneg = list(k_neg)
        self._apos = list(a_pos)
        self._aneg = list(a_neg)
        self._inv_kpos = 1.0 / math.fsum(self._kpos)
        self._inv_kneg = 1.0 / math.fsum(self._kneg)
        self._attraction = float(c)
        self._sigma1 = float(sigma1)
        self._g = curve.g
        self._vpos = curve.positive.viscous
        self._vneg = curve.negative.viscous
        self._f = [0.0] * self._n
        self._stuck = [True] * self._n
        self._dir = 0.0

    def step(self, velocity: float, dt: float) -> float:
        f = self._f
        stuck = self._stuck
        n = self._n
        if velocity == 0.0:
            if self._dir != 0.0:
                for i in range(n):
                    stuck[i] = True
                self._dir = 0.0
            total0 = 0.0
            for fi in f:
                total0 += fi
            return total0
        if velocity > 0.0:
            s = 1.0
            viscous = self._vpos * velocity
            k_s = self._kpos  # stiffness on the loaded side of the motion direction
            k_o = self._kneg  # stiffness on the other side
            alpha = self._apos
            inv_k = self._inv_kpos
        else:
            s = -1.0
            viscous = self._vneg * velocity
            k_s = self._kneg
            k_o = self._kpos
            alpha = self._aneg
            inv_k = self._inv_kneg
        if s != self._dir:
            for i in range(n):
                stuck[i] = True
            self._dir = s
        g = self._g(velocity)
        rate = self._attraction / g
        decay = _EXP(-rate * dt)
        dx = s * velocity * dt
        total = 0.0
        dsum = 0.0
        for i in range(n):
            fi = f[i]
            lim = alpha[i] * g
            if stuck[i]:
                sf = s * fi  # force in the direction of motion
                rem = dx
                if sf < 0.0:
                    ko = k_o[i]
                    if ko * rem < -sf:  # still relaxing the other side at the end
                        f[i] = fi + s * ko * rem
                        total += f[i]
                        dsum += ko * velocity
                        continue
                    rem -= -sf / ko
                    sf = 0.0
                ks = k_s[i]
                room = lim - sf
                if ks * rem < room:
                    fi = s * (sf + ks * rem)
                    dsum += ks * velocity
                elif room > 0.0:
                    fi = s * lim
                    stuck[i] = False
                else:
                    stuck[i] = False
                    target = s * lim
                    fi = target + (fi - target) * decay
                    dsum += rate * (target - fi)
            else:
                target = s * lim
                fi = target + (fi - target) * decay
                dsum += rate * (target - fi)
            f[i] = fi
            total += fi
        return total + self._sigma1 * dsum * inv_k + viscous

    def state(self) -> tuple[float, ...]:
        return (*self._f, *(0.0 if st else 1.0 for st in self._stuck))


# --------------------------------------------------------------------------------- profile


def random_profile(seed: int, steps: int) -> list[tuple[float, float]]:
    """``steps`` (velocity [m/s], dt [s]) pairs: runs of one sign at log-uniform speeds from
    1 um/s to 50 mm/s (presliding to full sliding), reversals, stops (v = 0) and dt mostly the
    plant's 100 us sub-step, else log-uniform 0.1 us to 3 ms, sometimes 0."""
    rng = np.random.default_rng(seed)
    out: list[tuple[float, float]] = []
    sign = 1.0
    while len(out) < steps:
        if rng.random() < 0.1:
            out.extend((0.0, float(rng.uniform(0.0, 1e-3))) for _ in range(rng.integers(1, 4)))
        if rng.random() < 0.6:
            sign = -sign
        speed = 10 ** rng.uniform(-6.0, -1.3)
        for _ in range(rng.integers(1, 60)):
            v = sign * speed * 10 ** rng.uniform(-0.3, 0.3)
            r = rng.random()
            dt = 1e-4 if r < 0.6 else 0.0 if r < 0.62 else 10 ** rng.uniform(-7.0, -2.5)
            out.append((float(v), float(dt)))
    return out[:steps]


def hexes(xs: tuple[float, ...]) -> list[str]:
    """The exact bits of each number (float.hex tells -0.0 from 0.0)."""
    return [x.hex() for x in xs]


def elements(k: list[float], alpha: list[float]) -> list[GMSElementParams]:
    return [GMSElementParams(ki, ai) for ki, ai in zip(k, alpha, strict=True)]


# ----------------------------------------------------------------------------------- tests


@pytest.mark.parametrize("sigma1", [0.0, 4000.0])
def test_one_set_is_bit_identical_to_the_pre_merge_model(sigma1: float) -> None:
    """002 Table 6.1, with and without the emulator's presliding damping."""
    new = GMSFriction.from_saturation_forces(CURVE, K, W, C, sigma1)
    alpha = [e.fraction for e in new.elements]  # W_i / fsum(W), as the presets build them
    ref = PreMergeGMS(CURVE, K, alpha, C, sigma1)
    flags_seen = set()
    for v, dt in random_profile(11, 40_000):
        force, expected = new.step(v, dt), ref.step(v, dt)
        assert force.hex() == expected.hex(), (v, dt)
        assert hexes(new.state()) == hexes(ref.state()), (v, dt)
        flags_seen.add(new.state()[4:])
    # the profile visits all sticking, all slipping and the partial states between
    assert {(0.0,) * 4, (1.0,) * 4, (1.0, 0.0, 0.0, 0.0), (1.0, 1.0, 0.0, 0.0)} <= flags_seen


@pytest.mark.parametrize(
    "k_neg",
    [K_NEG, [K[0], K_NEG[1], K[2], K_NEG[3]]],  # every stiffness differs / only some do
    ids=["all-differ", "some-differ"],
)
@pytest.mark.parametrize("sigma1", [0.0, 4000.0])
def test_directional_equals_the_pre_merge_directional_model(
    k_neg: list[float], sigma1: float
) -> None:
    """Split stiffnesses: the same arithmetic as before, so the same numbers (== compares
    values; a zero's sign may differ, being 0 + x where the old code had s (0 + x))."""
    new = GMSFriction(CURVE, elements(K, ALPHA), C, sigma1, negative=elements(k_neg, ALPHA_NEG))
    ref = PreMergeDirectionalGMS(CURVE, K, ALPHA, k_neg, ALPHA_NEG, C, sigma1)
    crossings = 0  # steps in which a sticking element's force changed sign
    for v, dt in random_profile(12, 40_000):
        before = new.state()
        assert new.step(v, dt) == ref.step(v, dt), (v, dt)
        after = new.state()
        assert after == ref.state(), (v, dt)
        crossings += sum(1 for i in range(4) if after[4 + i] == 0.0 and before[i] * after[i] < 0.0)
    assert crossings > 100  # the split at F_i = 0 is exercised


def test_directional_with_equal_stiffnesses_matches_the_pre_merge_model_closely() -> None:
    """Same stiffnesses, other fractions: the merged update does not split at F_i = 0 (void
    for a linear spring), the old one did; the two differ by rounding only."""
    new = GMSFriction(CURVE, elements(K, ALPHA), C, 4000.0, negative=elements(K, ALPHA_NEG))
    ref = PreMergeDirectionalGMS(CURVE, K, ALPHA, K, ALPHA_NEG, C, 4000.0)
    for v, dt in random_profile(13, 40_000):
        assert new.step(v, dt) == pytest.approx(ref.step(v, dt), rel=1e-12, abs=1e-12)
        assert np.allclose(new.state(), ref.state(), rtol=1e-12, atol=1e-12)


def test_directional_from_saturation_forces_matches_the_pre_merge_model() -> None:
    new = GMSFriction.from_saturation_forces(
        CURVE, K, W, C, negative_stiffnesses=K_NEG, negative_saturation_forces=W_NEG
    )
    a_pos = [e.fraction for e in new.elements]
    a_neg = [e.fraction for e in new.negative]
    ref = PreMergeDirectionalGMS(CURVE, K, a_pos, K_NEG, a_neg, C, 0.0)
    for v, dt in random_profile(14, 5_000):
        assert new.step(v, dt) == ref.step(v, dt)
