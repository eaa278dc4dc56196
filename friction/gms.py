"""Generalized Maxwell-Slip (GMS) friction (Al-Bender, Lampaert, Swevers 2005; 002 section 6.4).

N elementary slip blocks with springs act in parallel. Element i (stiffness k_i [N/m], fraction
alpha_i [-], sum alpha_i = 1) carries the force F_i [N]:

    stick:  dF_i/dt = k_i v                                until |F_i| reaches alpha_i g(v)
    slip:   dF_i/dt = sign(v) C (alpha_i - F_i / s(v)),   s(v) = sign(v) g(v)
                    = (C / g(v)) (sign(v) alpha_i g(v) - F_i)

so a slipping element is attracted to its share sign(v) alpha_i g(v) of the Stribeck curve with
the rate C / g(v) [1/s] (C [N/s] is the attraction parameter, frictional lag). A slipping element
returns to stick when the velocity changes sign or is zero. The total force is

    F = sum F_i + sigma1 (sum dF_i/dt) / K + Fv(v) v,       K = sum k_i

The sigma1 term [N s/m] is an optional presliding damping: in full stick it is sigma1 v (like
LuGre's sigma1 dz/dt), in steady slip it vanishes; it defaults to 0 (the pure GMS of the papers).

Exactness: for constant v over a step, g(v) is constant, so a sticking element moves linearly
until it reaches alpha_i g; it is clipped there at that instant and, since its attractor equals
the clip level, it stays there for the rest of the step. An element that is already beyond its
level (g fell because |v| grew) or slipping decays exponentially, exp(-C dt / g). Both are the
exact solutions, so one step of any length equals any number of smaller steps.

Directional element sets (002 section 8.2): optionally the negative direction has its own set
(k_i^-, alpha_i^-) beside the positive one (k_i^+, alpha_i^+), of equal length N (element i of
one set is the same asperity as element i of the other), each set's fractions summing to 1.

* A slipping element moving in direction d sits at (and is attracted to) d alpha_i^d g(v): the
  set of the current direction of motion governs sliding, so steady sliding follows the Stribeck
  curve in both directions and the virgin curve in direction d is the one-set virgin curve of
  that set.
* A sticking element is a bilinear spring: stiffness k_i^+ while it carries positive force,
  k_i^- while it carries negative force. The spring thus stays path-independent in stick, so
  small presliding loops close and a dithering element cannot ratchet, as it would if the
  stiffness followed the direction of motion. After a reversal the element first relaxes with
  the stiffness of the side it is loaded on, down to F_i = 0, then loads the other side with
  the other set's stiffness: two linear pieces, still exact for constant v.
* The presliding damping term uses K = sum k_i of the set of the current direction.

One set is the directional model with both sets equal. The split at F_i = 0 is then
mathematically void, so the stick update splits only if some k_i^+ != k_i^- (a flag fixed at
construction); otherwise it loads F_i + s k_i |v| dt (s = sign(v)), the one-set update, so one
set gives the one-set model's numbers bit for bit. That is also s (s F_i + k_i |v| dt), the
load in the direction of motion turned back, bit for bit up to the sign of a zero (negation
is exact and rounding to nearest is symmetric), so split and unsplit stick updates share one
line of code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from friction.base import FrictionModel
from friction.lugre import _check_curve_positive
from friction.stribeck import StribeckCurve
from kernel.errors import ModelError

_EXP = math.exp
_ALPHA_TOL = 1e-6

# per direction of motion: k_i of the side it loads, k_i of the other side, alpha_i, 1/K [1/(N/m)]
# and the viscous coefficient [N s/m]
_Side = tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...], float, float]


@dataclass(frozen=True)
class GMSElementParams:
    """One Maxwell-slip element: ``stiffness`` k_i [N/m] (> 0) and ``fraction`` alpha_i [-] (> 0),
    its share of the sliding force, W_i = alpha_i g(v) [N]."""

    stiffness: float
    fraction: float

    def __post_init__(self) -> None:
        if not self.stiffness > 0.0 or math.isinf(self.stiffness):
            raise ModelError(
                f"GMSElementParams: stiffness must be finite and > 0 N/m, got {self.stiffness!r}"
            )
        if not self.fraction > 0.0 or math.isinf(self.fraction):
            raise ModelError(
                f"GMSElementParams: fraction must be finite and > 0, got {self.fraction!r}"
            )


def _check_elements(elements: Sequence[GMSElementParams], owner: str, name: str) -> None:
    if len(elements) == 0:
        raise ModelError(f"{owner}: {name} needs at least one element")
    for e in elements:
        if not isinstance(e, GMSElementParams):
            raise ModelError(f"{owner}: {name} must hold GMSElementParams, got {e!r}")
    total = math.fsum(e.fraction for e in elements)
    if abs(total - 1.0) > _ALPHA_TOL:
        raise ModelError(
            f"{owner}: the fractions (alpha_i) of {name} must sum to 1 within {_ALPHA_TOL:g}, "
            f"got {total!r}"
        )


def _check_common(attraction: float, presliding_damping: float, owner: str) -> None:
    if not attraction > 0.0 or math.isinf(attraction):
        raise ModelError(f"{owner}: attraction C must be finite and > 0 N/s, got {attraction!r}")
    if not presliding_damping >= 0.0 or math.isinf(presliding_damping):
        raise ModelError(
            f"{owner}: presliding_damping sigma1 must be finite and >= 0 N s/m, "
            f"got {presliding_damping!r}"
        )


def _elements_from_saturation(
    stiffnesses: Sequence[float], saturation_forces: Sequence[float], owner: str, name: str
) -> list[GMSElementParams]:
    if len(stiffnesses) != len(saturation_forces):
        raise ModelError(
            f"{owner}: {name}: stiffnesses ({len(stiffnesses)}) and saturation_forces "
            f"({len(saturation_forces)}) must have the same length"
        )
    if len(stiffnesses) == 0:
        raise ModelError(f"{owner}: {name} needs at least one element")
    for w in saturation_forces:
        if not w > 0.0 or math.isinf(w):
            raise ModelError(
                f"{owner}: {name}: saturation_forces W_i must be finite and > 0 N, got {w!r}"
            )
    total = math.fsum(saturation_forces)
    return [
        GMSElementParams(float(k), float(w) / total)
        for k, w in zip(stiffnesses, saturation_forces, strict=True)
    ]


class GMSFriction(FrictionModel):
    """Generalized Maxwell-slip friction with N elements on a :class:`StribeckCurve`.

    curve: g(v) [N] (both sides need g > 0) and the viscous force Fv(v) v [N];
    elements: at least one :class:`GMSElementParams`, fractions summing to 1 (within 1e-6), the
    set of both directions or, with ``negative``, of the positive one; attraction: C [N/s]
    (> 0); presliding_damping: sigma1 [N s/m] (>= 0, default 0); negative: the negative
    direction's set (as many elements as ``elements``), default ``elements`` (one set).

    The virgin state is all F_i = 0, all elements sticking. ``state()`` returns the N element
    forces F_i [N] followed by N slip flags (1.0 slipping, 0.0 sticking): length 2 N.
    """

    __slots__ = (
        "_attraction",
        "_bilinear",
        "_dir",
        "_f",
        "_g",
        "_n",
        "_neg",
        "_pos",
        "_sigma1",
        "_stuck",
        "curve",
        "elements",
        "negative",
    )

    def __init__(
        self,
        curve: StribeckCurve,
        elements: Sequence[GMSElementParams],
        attraction: float,
        presliding_damping: float = 0.0,
        *,
        negative: Sequence[GMSElementParams] | None = None,
    ) -> None:
        owner = "GMSFriction"
        _check_curve_positive(curve, owner)
        _check_elements(elements, owner, "elements")
        if negative is not None:
            _check_elements(negative, owner, "negative")
            if len(negative) != len(elements):
                raise ModelError(
                    f"{owner}: elements ({len(elements)}) and negative ({len(negative)}) must "
                    "have the same number of elements"
                )
        _check_common(attraction, presliding_damping, owner)
        self.curve = curve
        self.elements: tuple[GMSElementParams, ...] = tuple(elements)
        self.negative: tuple[GMSElementParams, ...] = (
            self.elements if negative is None else tuple(negative)
        )
        self._n = len(self.elements)
        k_pos = tuple(e.stiffness for e in self.elements)
        k_neg = tuple(e.stiffness for e in self.negative)
        a_pos = tuple(e.fraction for e in self.elements)
        a_neg = tuple(e.fraction for e in self.negative)
        self._pos: _Side = (k_pos, k_neg, a_pos, 1.0 / math.fsum(k_pos), curve.positive.viscous)
        self._neg: _Side = (k_neg, k_pos, a_neg, 1.0 / math.fsum(k_neg), curve.negative.viscous)
        self._bilinear = k_pos != k_neg  # split the stick update at F_i = 0
        self._attraction = float(attraction)
        self._sigma1 = float(presliding_damping)
        self._g = curve.g
        self._f = [0.0] * self._n
        self._stuck = [True] * self._n
        self._dir = 0.0

    @classmethod
    def from_saturation_forces(
        cls,
        curve: StribeckCurve,
        stiffnesses: Sequence[float],
        saturation_forces: Sequence[float],
        attraction: float,
        presliding_damping: float = 0.0,
        *,
        negative_stiffnesses: Sequence[float] | None = None,
        negative_saturation_forces: Sequence[float] | None = None,
    ) -> GMSFriction:
        """Build from stiffnesses k_i [N/m] and saturation forces W_i [N] (002 Table 6.1):
        alpha_i = W_i / sum(W); the ``negative_`` pair (both or neither) is the negative
        direction's set, alpha_i^- = W_i^- / sum(W^-)."""
        owner = "GMSFriction"
        elements = _elements_from_saturation(stiffnesses, saturation_forces, owner, "elements")
        if negative_stiffnesses is None and negative_saturation_forces is None:
            return cls(curve, elements, attraction, presliding_damping)
        if negative_stiffnesses is None or negative_saturation_forces is None:
            raise ModelError(
                f"{owner}: give both negative_stiffnesses and negative_saturation_forces or neither"
            )
        negative = _elements_from_saturation(
            negative_stiffnesses, negative_saturation_forces, owner, "negative"
        )
        return cls(curve, elements, attraction, presliding_damping, negative=negative)

    @property
    def attraction(self) -> float:
        """C [N/s]."""
        return self._attraction

    @property
    def presliding_damping(self) -> float:
        """sigma1 [N s/m]."""
        return self._sigma1

    @property
    def total_stiffness(self) -> float:
        """K = sum k_i [N/m] of ``elements``, the presliding stiffness from the virgin state
        (in the positive direction if the sets differ)."""
        return 1.0 / self._pos[3]

    def step(self, velocity: float, dt: float) -> float:
        """Advance over ``dt`` [s] at ``velocity`` [m/s]; return the force [N] at the end."""
        if dt < 0.0:
            raise ModelError(f"GMSFriction.step: dt must be >= 0 s, got {dt!r}")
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
            k_s, k_o, alpha, inv_k, viscous = self._pos
        else:
            s = -1.0
            k_s, k_o, alpha, inv_k, viscous = self._neg
        if s != self._dir:
            for i in range(n):
                stuck[i] = True
            self._dir = s
        g = self._g(velocity)
        rate = self._attraction / g
        decay = _EXP(-rate * dt)
        dx = s * velocity * dt  # travelled distance |v| dt [m]
        bilinear = self._bilinear
        total = 0.0
        dsum = 0.0
        for i in range(n):
            fi = f[i]
            lim = alpha[i] * g
            if stuck[i]:
                sf = s * fi  # force in the direction of motion
                ks = k_s[i]
                if bilinear and sf < 0.0:  # loaded on the other side: relax it with k_o first
                    ko = k_o[i]
                    if ko * dx < -sf:  # still relaxing at the end of the step
                        fi += s * ko * dx
                        f[i] = fi
                        total += fi
                        dsum += ko * velocity
                        continue
                    load = ks * (dx + sf / ko)  # then load this side over the rest
                    sf = fi = 0.0
                else:
                    load = ks * dx
                room = lim - sf
                if load < room:
                    fi += s * load
                    dsum += ks * velocity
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
        return total + self._sigma1 * dsum * inv_k + viscous * velocity

    def reset(self) -> None:
        for i in range(self._n):
            self._f[i] = 0.0
            self._stuck[i] = True
        self._dir = 0.0

    def state(self) -> tuple[float, ...]:
        return (*self._f, *(0.0 if st else 1.0 for st in self._stuck))
