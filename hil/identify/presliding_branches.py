"""Presliding loops under a force excitation, read through an encoder of resolution q.

A presliding experiment drives the axis with a known force (the triangle the controller sends)
and reads the displacement as counts. Every model here is therefore run *in force*: given the
force history it gives, per sample, the branch the model is on (its turning point and
direction), from which the model's force over any displacement of that branch follows. The
quantisation-aware residual compares the measured force with the model's force over the
interval of displacements the measured count allows: a reading of n counts (relative to the
count at rest) means the true displacement lies in [(n - phi) q, (n + 1 - phi) q], phi in
[0, 1] the unknown position of the rest point within its count. The residual of a sample is
the distance of its force from the model's force interval over that displacement interval
(zero inside), so that a model is not penalised for what the encoder cannot see.

Two models of the loop:

- Maxwell-slip (Masing): virgin curve F = Fv(x) = sum_i k_i min(x, d_i); a branch from a
  turning point (x_r, F_r) in direction s is F = F_r + 2 s Fv(s (x - x_r) / 2); a branch that
  passes the turning point before its own closes that minor loop (wiping out both).
- LuGre at quasi-static presliding (F = sigma0 z, g(0) = Fs): up from (x_r, F_r)
  F = Fs - (Fs - F_r) exp(-sigma0 (x - x_r) / Fs), down likewise mirrored; no memory beyond
  the last turning point.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "Branches",
    "count_interval",
    "force_turns",
    "interval_residual",
    "lugre_branches",
    "lugre_force",
    "masing_branches",
    "masing_force",
    "virgin_curve",
    "virgin_inverse",
]


@dataclass(frozen=True)
class Branches:
    """Per sample: the model's turning point (x_r [m], F_r [N]), the branch's direction s
    (+1 or -1) and its factor (1 on the virgin curve from rest, 2 on a Masing branch)."""

    x_r: FloatArray
    f_r: FloatArray
    direction: FloatArray
    factor: FloatArray


def force_turns(force: FloatArray) -> list[int]:
    """Indices of the force history's start, its turning points (strict local extremes of a
    piecewise-monotone excitation, plateaus taken at their first sample) and its end."""
    f = np.asarray(force, dtype=float)
    turns = [0]
    direction = 0.0
    last = 0
    for i in range(1, f.size):
        step = f[i] - f[last]
        if step == 0.0:
            continue
        s = 1.0 if step > 0.0 else -1.0
        if direction != 0.0 and s != direction:
            turns.append(last)
        direction, last = s, i
    if turns[-1] != f.size - 1:
        turns.append(f.size - 1)
    return turns


def virgin_curve(
    stiffnesses: FloatArray, breakpoints: FloatArray
) -> Callable[[FloatArray], FloatArray]:
    """Fv(x) = sum_i k_i min(x, d_i) [N] for x >= 0 [m]."""
    k = np.asarray(stiffnesses, dtype=float)
    d = np.asarray(breakpoints, dtype=float)

    def curve(x: FloatArray) -> FloatArray:
        xx = np.maximum(np.asarray(x, dtype=float), 0.0)
        out: FloatArray = np.minimum(xx[..., None], d).dot(k)
        return out

    return curve


def virgin_inverse(
    stiffnesses: FloatArray, breakpoints: FloatArray
) -> Callable[[FloatArray], FloatArray]:
    """Xv(F) [m], the inverse of :func:`virgin_curve` on [0, sum W]; beyond sum W (the model
    would slide) continued at a millionth of the last stiffness, so that it stays finite."""
    k = np.asarray(stiffnesses, dtype=float)
    d = np.asarray(breakpoints, dtype=float)
    order = np.argsort(d)
    k, d = k[order], d[order]
    knots_x = np.concatenate([[0.0], d])
    knots_f = virgin_curve(k, d)(knots_x)
    last = max(float(k[-1]) * 1e-6, 1e-12)

    def inverse(f: FloatArray) -> FloatArray:
        ff = np.maximum(np.asarray(f, dtype=float), 0.0)
        x: FloatArray = np.interp(ff, knots_f, knots_x)
        beyond = ff > knots_f[-1]
        return np.where(beyond, knots_x[-1] + (ff - knots_f[-1]) / last, x)

    return inverse


def masing_branches(
    force: FloatArray,
    inverse: Callable[[FloatArray], FloatArray],
) -> Branches:
    """The Maxwell-slip (Masing) branch of every sample of a force history from rest in the
    virgin state; ``inverse`` is the virgin curve's inverse Xv (:func:`virgin_inverse`)."""
    f = np.asarray(force, dtype=float)
    n = f.size
    x_r, f_r = np.zeros(n), np.zeros(n)
    sign, factor = np.ones(n), np.ones(n)
    stack: list[tuple[float, float]] = []  # turning points (F, x), oldest first
    turns = force_turns(f)
    for a, b in itertools.pairwise(turns):
        s = 1.0 if f[b] >= f[a] else -1.0
        if a > 0:  # a is a turning point: its state is where the previous branch ended
            stack.append((float(f[a]), _position(float(f[a]), stack, inverse)))
        start = a + 1 if a > 0 else 0
        i = start
        while i <= b:
            # the branch in force: from the stack's top (or the virgin curve)
            limit = _limit(stack, s)
            seg = np.arange(i, b + 1)
            if limit is not None:
                beyond = np.nonzero(s * f[seg] > s * limit)[0]
                end = int(seg[beyond[0]]) if beyond.size else b + 1
            else:
                end = b + 1
            if stack:
                fr, xr = stack[-1]
                x_r[i:end], f_r[i:end], factor[i:end] = xr, fr, 2.0
            else:
                x_r[i:end], f_r[i:end], factor[i:end] = 0.0, 0.0, 1.0
            sign[i:end] = s
            if end > b:
                break
            del stack[-2 if len(stack) >= 2 else -1 :]  # the minor loop closes: wipe it out
            i = end
    return Branches(x_r, f_r, sign, factor)


def _limit(stack: list[tuple[float, float]], s: float) -> float | None:
    """The force at which the current branch (direction s) closes its loop: the turning point
    before the top; the mirror of the virgin extreme for a branch from the virgin curve."""
    if len(stack) >= 2:
        return stack[-2][0]
    if len(stack) == 1:
        return -stack[0][0]
    return None


def _position(
    f: float, stack: list[tuple[float, float]], inverse: Callable[[FloatArray], FloatArray]
) -> float:
    """The model's displacement at force f on the branch that ends there (before f is
    pushed): from the top of ``stack`` (Masing), or the virgin curve."""
    if not stack:
        return float(np.sign(f) * inverse(np.array([abs(f)]))[0])
    fr, xr = stack[-1]
    s = 1.0 if f >= fr else -1.0
    return float(xr + s * 2.0 * inverse(np.array([abs(f - fr) / 2.0]))[0])


def masing_force(
    x: FloatArray, branches: Branches, curve: Callable[[FloatArray], FloatArray]
) -> FloatArray:
    """The Maxwell-slip force [N] at displacements x [m] (one per sample) on each sample's
    branch; a displacement behind the branch's turning point gives its turning force."""
    s, m = branches.direction, branches.factor
    travel = np.maximum(s * (np.asarray(x, dtype=float) - branches.x_r), 0.0)
    out: FloatArray = branches.f_r + s * m * curve(travel / m)
    return out


def lugre_branches(
    force: FloatArray,
    sigma0: float,
    level: float,
    start: tuple[float, float] = (0.0, 0.0),
) -> Branches:
    """LuGre's quasi-static presliding branch of every sample (turning points in force, the
    displacement at each from the branch before): sigma0 [N/m], level = g(0) [N]; the history
    begins at the state
    ``start`` (x [m], F [N]): rest, or a turning point."""
    f = np.asarray(force, dtype=float)
    n = f.size
    x_r, f_r, sign = np.zeros(n), np.zeros(n), np.ones(n)
    turns = force_turns(f)
    xr, fr = start
    for a, b in itertools.pairwise(turns):
        s = 1.0 if f[b] >= f[a] else -1.0
        if a > 0:
            xr = _lugre_travel(xr, fr, float(f[a]), -s, sigma0, level)
            fr = float(f[a])
        first = a + 1 if a > 0 else 0
        x_r[first : b + 1], f_r[first : b + 1], sign[first : b + 1] = xr, fr, s
    return Branches(x_r, f_r, sign, np.ones(n))


def _lugre_travel(xr: float, fr: float, f: float, s: float, sigma0: float, level: float) -> float:
    """The displacement where a LuGre branch from (xr, fr) in direction s reaches force f."""
    gap0 = level - s * fr
    gap = max(level - s * f, level * 1e-9)
    return xr + s * (level / sigma0) * float(np.log(max(gap0, level * 1e-9) / gap))


def lugre_force(x: FloatArray, branches: Branches, sigma0: float, level: float) -> FloatArray:
    """LuGre's quasi-static presliding force [N] at displacements x [m] on each branch."""
    s = branches.direction
    travel = np.maximum(s * (np.asarray(x, dtype=float) - branches.x_r), 0.0)
    out: FloatArray = s * level - (s * level - branches.f_r) * np.exp(-sigma0 * travel / level)
    return out


def count_interval(
    displacement: FloatArray, quantisation: float, phase: float
) -> tuple[FloatArray, FloatArray]:
    """The true displacements [m] a measured one (relative to rest, a multiple of q) allows:
    [(n - phase) q, (n + 1 - phase) q], n the count relative to rest."""
    counts = np.round(np.asarray(displacement, dtype=float) / quantisation)
    low = (counts - phase) * quantisation
    return low, low + quantisation


def interval_residual(force: FloatArray, low: FloatArray, high: FloatArray) -> FloatArray:
    """The distance [N] of each measured force from the model's interval [low, high]."""
    f = np.asarray(force, dtype=float)
    lo, hi = np.minimum(low, high), np.maximum(low, high)
    out: FloatArray = np.maximum(lo - f, 0.0) + np.maximum(f - hi, 0.0)
    return out
