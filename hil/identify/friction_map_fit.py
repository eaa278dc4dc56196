"""002 5.1's friction map: friction over velocity from constant-velocity runs, and its fit.

Friction at a velocity is the force the drive was commanded (``u_sent``), averaged over each
settled constant-velocity part of the reference (where the reference's acceleration is 0, so
the command is the friction the axis overcomes, plus its ripple); the part's velocity is its
measured travel over its time (the encoder's, not the tacho's, whose offset shows at 1e-4 m/s).

Friction also varies with the position (002 figure 5.2: a misalignment trend and an irregular
spread). The longest part in each direction (a run over the whole stroke, ``map_velocity`` of
the reference) gives the friction over the position at one velocity; divided by its mean it is
a relative profile p(x), in bins of ``bin_width``. Every other part's force is then averaged as
|F| / p(x) (where the profile reaches), which takes out the position dependence that a slow
run, measured over a fraction of a millimetre, cannot average: the map is then the friction of
the stroke's average position.

The fit per direction is 002 Table 5.1's model,

    g(v) = Fc + (Fs - Fc) exp(-|v / vs|^ds),      F = g(v) + Fv |v|

by scipy's least squares (trust region, bounds: levels and Fv >= 0, 0.1 <= ds <= 5), with 95 %
confidence intervals from the Jacobian at the optimum, the residual variance and Student's t.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize, stats

from hil.identify.errors import IdentificationError

__all__ = [
    "FrictionMapFit",
    "FrictionPoint",
    "PositionProfile",
    "StribeckFit",
    "constant_parts",
    "fit_friction_map",
    "fit_stribeck",
    "stribeck_force",
]

FloatArray = NDArray[np.float64]
PARAMETERS = ("coulomb", "static", "viscous", "stribeck_velocity", "shape")
"""The fitted parameters, named as in a compensator preset's curve tables."""
MIN_VELOCITIES = 6
"""Velocities per direction the five-parameter fit needs (one more than its parameters)."""


def stribeck_force(
    v: ArrayLike, fc: float, fs: float, fv: float, vs: float, ds: float
) -> FloatArray:
    """|F| [N] of Table 5.1's model at the speeds |v| [m/s]."""
    speed = np.abs(np.asarray(v, dtype=float))
    return np.asarray(fc + (fs - fc) * np.exp(-((speed / vs) ** ds)) + fv * speed, dtype=float)


@dataclass(frozen=True)
class StribeckFit:
    """One direction's fit: ``values`` and their 95 % ``intervals`` (half-widths) by name
    (:data:`PARAMETERS`), the residual (RMS [N], and relative to the fitted forces' range),
    and the points fitted."""

    values: dict[str, float]
    intervals: dict[str, float]
    rms: float
    residual: float
    speeds: tuple[float, ...]
    forces: tuple[float, ...]

    def force(self, v: ArrayLike) -> FloatArray:
        """The fitted |F| [N] at the speeds |v|."""
        p = self.values
        return stribeck_force(
            v, p["coulomb"], p["static"], p["viscous"], p["stribeck_velocity"], p["shape"]
        )


@dataclass(frozen=True)
class FrictionPoint:
    """A constant-velocity part: its measured ``velocity`` [m/s] (signed), the mean friction
    ``force`` [N] (signed; corrected for the position when a profile was given), the raw mean
    ``raw_force`` [N], the positions it covered [m] and its sample count."""

    velocity: float
    force: float
    raw_force: float
    low: float
    high: float
    samples: int


@dataclass(frozen=True)
class PositionProfile:
    """The friction over the position at one velocity, per direction: bin centres [m], the
    mean |F| [N] in each, and the relative profile (|F| over its mean)."""

    velocity: float
    positions: FloatArray
    forces: FloatArray

    @property
    def relative(self) -> FloatArray:
        return np.asarray(self.forces / self.forces.mean(), dtype=float)

    def scale(self, x: ArrayLike) -> FloatArray:
        """p(x) [-], 1 outside the profile's positions."""
        xs = np.asarray(x, dtype=float)
        p = np.interp(xs, self.positions, self.relative)
        inside = (xs >= self.positions[0]) & (xs <= self.positions[-1])
        return np.where(inside, p, 1.0)


@dataclass(frozen=True)
class FrictionMapFit:
    """The friction map and its fits: ``positive`` and ``negative`` (velocity signs), the
    points, and the position profiles (None where no part was long enough)."""

    positive: StribeckFit
    negative: StribeckFit
    points: tuple[FrictionPoint, ...]
    profiles: dict[int, PositionProfile | None]


def constant_parts(
    t: ArrayLike, ref_velocity: ArrayLike, ref_acceleration: ArrayLike,
    settle_time: float = 0.25, settle_distance: float = 1e-3,
) -> list[tuple[int, int, float]]:  # fmt: skip
    """The settled constant-velocity parts of a recorded reference: (first, end) sample
    indices and the reference velocity [m/s] of every run of samples at a constant velocity
    != 0 with zero acceleration, without its first max(settle_time, settle_distance / |v|) s
    (:func:`hil.reference.constant_velocity.settle_time`)."""
    tt = np.asarray(t, dtype=float)
    v = np.asarray(ref_velocity, dtype=float)
    a = np.asarray(ref_acceleration, dtype=float)
    held = (a == 0.0) & (v != 0.0)
    same = np.concatenate(([False], held[1:] & held[:-1] & np.isclose(v[1:], v[:-1], rtol=1e-9)))
    parts: list[tuple[int, int, float]] = []
    i, n = 0, len(v)
    while i < n:
        if not held[i]:
            i += 1
            continue
        j = i + 1
        while j < n and same[j]:
            j += 1
        velocity = float(v[i])
        first = int(np.searchsorted(tt, tt[i] + max(settle_time, settle_distance / abs(velocity))))
        if j - first >= 10:
            parts.append((first, j, velocity))
        i = j
    return parts


def _profile(
    position: FloatArray, force: FloatArray, velocity: float, bin_width: float
) -> PositionProfile:
    edges = np.arange(position.min(), position.max() + bin_width, bin_width)
    index = np.clip(np.digitize(position, edges) - 1, 0, len(edges) - 2)
    counts = np.bincount(index, minlength=len(edges) - 1)
    sums = np.bincount(index, weights=np.abs(force), minlength=len(edges) - 1)
    keep = counts > 0
    centres = 0.5 * (edges[:-1] + edges[1:])
    return PositionProfile(velocity, centres[keep], sums[keep] / counts[keep])


def friction_points(
    t: ArrayLike, position: ArrayLike, force: ArrayLike, parts: Sequence[tuple[int, int, float]],
    *, bin_width: float = 1e-4, map_distance: float = 0.02,
) -> tuple[list[FrictionPoint], dict[int, PositionProfile | None]]:  # fmt: skip
    """The friction of every part, corrected by the position profile of the longest part of
    its direction (if that covers at least ``map_distance`` [m]).

    :raises IdentificationError: no part, or an axis that did not move in one.
    """
    tt = np.asarray(t, dtype=float)
    x = np.asarray(position, dtype=float)
    f = np.asarray(force, dtype=float)
    if not parts:
        raise IdentificationError(
            "friction map", "no constant-velocity part in the record (reference acceleration 0, "
            "velocity != 0): run it with the constant-velocity reference",
        )  # fmt: skip
    profiles: dict[int, PositionProfile | None] = {}
    for sign in (1, -1):
        mine = [p for p in parts if p[2] * sign > 0]
        longest = max(mine, key=lambda p: abs(x[p[1] - 1] - x[p[0]]), default=None)
        if longest is None or abs(x[longest[1] - 1] - x[longest[0]]) < map_distance:
            profiles[sign] = None
            continue
        i, j, v = longest
        profiles[sign] = _profile(x[i:j], f[i:j], v, bin_width)
    points: list[FrictionPoint] = []
    for i, j, v_ref in parts:
        travel = x[j - 1] - x[i]
        duration = tt[j - 1] - tt[i]
        if travel * v_ref <= 0.0 or abs(travel) < 0.2 * abs(v_ref) * duration:
            raise IdentificationError(
                "friction map", f"no motion at {v_ref:g} m/s from t = {tt[i]:.2f} s (the axis "
                f"moved {travel:.3g} m of the reference's {v_ref * duration:.3g} m)",
            )  # fmt: skip
        profile = profiles[1 if v_ref > 0 else -1]
        raw = float(np.mean(f[i:j]))
        corrected = raw if profile is None else float(np.mean(f[i:j] / profile.scale(x[i:j])))
        points.append(
            FrictionPoint(float(travel / duration), corrected, raw, float(x[i:j].min()),
                          float(x[i:j].max()), j - i)
        )  # fmt: skip
    return points, profiles


def _guess(speeds: FloatArray, forces: FloatArray) -> list[float]:
    order = np.argsort(speeds)
    s, f = speeds[order], forces[order]
    high = s >= np.median(s)
    slope, intercept = np.polyfit(s[high], f[high], 1) if high.sum() >= 2 else (0.0, f.mean())
    fv, fc = max(float(slope), 0.0), max(float(intercept), 0.0)
    excess = f - fc - fv * s
    fs = fc + max(float(excess[:2].max()), 1e-3)
    half = np.nonzero(excess < 0.5 * (fs - fc))[0]
    vs = float(s[half[0]]) if len(half) else float(np.median(s))
    return [fc, fs, fv, math.log(max(vs, 1e-9)), 1.0]


def fit_stribeck(velocities: ArrayLike, forces: ArrayLike, direction: str = "") -> StribeckFit:
    """Fit Table 5.1's model to friction magnitudes at the speeds |v| of one direction.

    :raises IdentificationError: fewer than :data:`MIN_VELOCITIES` distinct velocities, or a
        fit whose parameters the data leave undetermined.
    """
    speeds = np.abs(np.asarray(velocities, dtype=float))
    f = np.abs(np.asarray(forces, dtype=float))
    what = f"friction map{' (' + direction + ')' if direction else ''}"
    distinct = len(np.unique(np.round(np.log(speeds), 3))) if len(speeds) else 0
    if distinct < MIN_VELOCITIES:
        raise IdentificationError(
            what, f"at least {MIN_VELOCITIES} velocities per direction for the five parameters "
            f"of Table 5.1's model, got {distinct}",
        )  # fmt: skip
    spread = float(np.log10(speeds.max() / speeds.min()))
    if spread < 1.0:
        raise IdentificationError(
            what, f"velocities spanning at least a decade (the Stribeck part and the viscous "
            f"part), got {spread:.2f} decades",
        )  # fmt: skip

    def residuals(p: FloatArray) -> FloatArray:
        return np.asarray(stribeck_force(speeds, p[0], p[1], p[2], math.exp(p[3]), p[4]) - f)

    low = [0.0, 0.0, 0.0, math.log(speeds.min() / 100.0), 0.1]
    high = [np.inf, np.inf, np.inf, math.log(speeds.max()), 5.0]
    best: optimize.OptimizeResult | None = None
    guess = _guess(speeds, f)
    for shape in (0.5, 1.0, 2.0):
        start = np.clip([*guess[:4], shape], np.add(low, 1e-9), np.subtract(high, 1e-9))
        result = optimize.least_squares(residuals, start, bounds=(low, high), x_scale="jac")
        if best is None or result.cost < best.cost:
            best = result
    assert best is not None
    p = best.x
    vs = math.exp(p[3])
    jac = np.array(best.jac, dtype=float)
    jac[:, 3] /= vs  # d/d(vs) from d/d(log vs)
    dof = len(f) - len(p)
    rss = float(np.sum(best.fun**2))
    try:
        cov = np.linalg.inv(jac.T @ jac) * (rss / dof if dof > 0 else math.inf)
    except np.linalg.LinAlgError as err:
        raise IdentificationError(
            what, "data that determine every parameter (singular fit)"
        ) from err
    t = float(stats.t.ppf(0.975, dof)) if dof > 0 else math.inf
    values = dict(
        zip(PARAMETERS, (float(p[0]), float(p[1]), float(p[2]), vs, float(p[4])), strict=True)
    )
    intervals = {k: float(t * math.sqrt(max(cov[i, i], 0.0))) for i, k in enumerate(PARAMETERS)}
    rms = math.sqrt(rss / len(f))
    span = float(f.max() - f.min())
    return StribeckFit(
        values, intervals, rms, rms / span if span > 0 else math.inf,
        tuple(float(s) for s in speeds), tuple(float(v) for v in f),
    )  # fmt: skip


def fit_friction_map(
    t: ArrayLike, position: ArrayLike, force: ArrayLike, ref_velocity: ArrayLike,
    ref_acceleration: ArrayLike, *, commanded: ArrayLike | None = None,
    settle_time: float = 0.25, settle_distance: float = 1e-3, bin_width: float = 1e-4,
) -> FrictionMapFit:  # fmt: skip
    """The friction map of a record (SI arrays of one sample per cycle) and its fit per
    direction. ``force`` is what the drive applied (``u_sent``); ``commanded`` (``u_total``),
    when given, shows clipping: a part where the two differ is refused.

    :raises IdentificationError: no constant-velocity part, no motion, clipped force, one
        direction only, too few velocities.
    """
    parts = constant_parts(t, ref_velocity, ref_acceleration, settle_time, settle_distance)
    f = np.asarray(force, dtype=float)
    if commanded is not None:
        u = np.asarray(commanded, dtype=float)
        for i, j, v in parts:
            if np.any(np.abs(u[i:j] - f[i:j]) > 1e-6 * np.maximum(1.0, np.abs(u[i:j]))):
                raise IdentificationError(
                    "friction map", f"clipped force at {v:g} m/s (the command exceeded the "
                    "drive's force limit): lower the velocity or the acceleration",
                )  # fmt: skip
    points, profiles = friction_points(t, position, f, parts, bin_width=bin_width)
    sides = {sign: [p for p in points if p.velocity * sign > 0] for sign in (1, -1)}
    for sign, name in ((1, "positive"), (-1, "negative")):
        if not sides[sign]:
            raise IdentificationError(
                "friction map", f"runs in both directions, got none in the {name} direction"
            )
    fits = {
        sign: fit_stribeck([p.velocity for p in mine], [p.force for p in mine], name)
        for (sign, mine), name in zip(sides.items(), ("positive", "negative"), strict=True)
    }
    return FrictionMapFit(fits[1], fits[-1], tuple(points), profiles)
