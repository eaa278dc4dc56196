"""Presliding fits: Maxwell-slip elements, initial stiffness, presliding length, sinc build-up.

The data is a presliding (quasi-static) record in time order: the displacement x [m] of the load
from rest and the friction force F [N] (at quasi-static presliding the applied force). The loop
starts at rest, in the virgin state, rises along the *virgin curve* to the first reversal, then
comes back along a *reversal curve* (002 section 5.3, figure 5.6).

Maxwell-slip (002 appendix C, the hysteresis part of GMS): N elasto-plastic elements in parallel,
element i a spring k_i [N/m] in series with a slip block that holds up to W_i [N]. From the virgin
state the force is

    F(x) = sum_i min(k_i x, W_i) = sum_i k_i min(x, d_i),      d_i = W_i / k_i

a piecewise-linear curve with breakpoints d_1 < d_2 < ... (elements sorted by d_i): the slope
before d_1 is K = sum k_i, each breakpoint drops the slope by the k_i of the element that
saturates there. After a reversal every element relaxes and reloads over twice its d_i (the
Masing rule appendix C reads its Delta F_i = 2 alpha_i Fc off). This bench's GMS model
(:class:`friction.gms.GMSFriction`) saturates element i at alpha_i g(v) with alpha_i = W_i / sum W;
:meth:`MaxwellSlipFit.forces` runs it on a constant curve g = sum W, which makes it exactly this
Maxwell-slip model. The fitted W_i are the measured saturation forces, in the form of
``[kinds.gms.gms] saturation_forces`` of ``hil/compensation/presets/PLANT.toml`` (where only
their ratios, the alpha_i, are used).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize

from friction.gms import GMSFriction
from friction.sinc import sinc_shape
from friction.stribeck import StribeckCurve, StribeckParams
from hil.identify import presliding_branches as pb
from hil.identify.errors import IdentificationError

__all__ = [
    "HOLD",
    "LuGreLoopFit",
    "MaxwellSlipFit",
    "SincFit",
    "fit_lugre_loop",
    "fit_maxwell_slip",
    "fit_sinc",
    "initial_stiffness",
    "presliding_displacement",
    "split_loop",
]

METHODS: Final = ("construction", "least-squares")
REVERSAL_FRACTION: Final = 0.02
"""A reversal is a return by more than this fraction of the excursion so far (noise-proof)."""
INITIAL_FRACTION: Final = 0.2
""":func:`initial_stiffness` fits the virgin curve up to this fraction of its peak force."""
_BINS: Final = 120  # displacement bins per branch the fits condense the record to

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MaxwellSlipFit:
    """N Maxwell-slip elements fitted to a presliding loop.

    stiffnesses: k_i [N/m]; saturation_forces: W_i [N] (element i slips at W_i, i.e. after
    d_i = W_i / k_i of travel from the virgin state), sorted by d_i; method: "construction" or
    "least-squares"; residual: RMS force residual over the whole record divided by its force
    range [-] (with a quantisation: the distance from the model's force over the displacements
    each count allows, :mod:`hil.identify.presliding_branches`); force_range: max F - min F of
    the record [N]; direction: +1 or -1, the direction of the virgin motion; quantisation: the
    encoder's resolution q [m] the fit knew (0: exact displacements); lumped: how many elements
    saturate within one count and were lumped into the first (stiffest) one, whose stiffness
    the data then bound only from below by stiffness_bound = W_1 / q [N/m] (0 when none);
    count_residual: with a quantisation, the RMS distance of the model's displacement under
    the measured force from the displacements each count allows, in counts [-].
    """

    stiffnesses: tuple[float, ...]
    saturation_forces: tuple[float, ...]
    method: str
    residual: float
    force_range: float
    direction: float = 1.0
    quantisation: float = 0.0
    lumped: int = 0
    stiffness_bound: float = 0.0
    count_residual: float = 0.0

    @property
    def total_stiffness(self) -> float:
        """K = sum k_i [N/m], the initial presliding stiffness."""
        return math.fsum(self.stiffnesses)

    @property
    def fractions(self) -> tuple[float, ...]:
        """alpha_i = W_i / sum W [-], the GMS fractions."""
        total = math.fsum(self.saturation_forces)
        return tuple(w / total for w in self.saturation_forces)

    def forces(self, displacement: ArrayLike) -> FloatArray:
        """The model's force [N] along a displacement history [m] (measured from the rest
        position: the first sample is the origin) from the virgin state, simulated by this
        bench's GMS model on a constant Stribeck curve g = sum W (pure Maxwell-slip; the model
        is rate-independent, so the sample spacing in time does not matter)."""
        x = np.asarray(displacement, dtype=float)
        total = math.fsum(self.saturation_forces)
        level = StribeckParams(total, total, 0.0, 1.0)
        model = GMSFriction.from_saturation_forces(
            StribeckCurve.symmetric(level), self.stiffnesses, self.saturation_forces, 1.0
        )
        out = np.zeros(x.size)
        if x.size == 0:
            return out
        step = model.step
        previous = float(x[0])
        for i, xi in enumerate(x.tolist()):
            out[i] = step(xi - previous, 1.0)  # velocity dx per unit "time": exact, any step
            previous = xi
        return out


def _arrays(displacement: ArrayLike, force: ArrayLike, owner: str) -> tuple[FloatArray, FloatArray]:
    x = np.asarray(displacement, dtype=float).ravel()
    f = np.asarray(force, dtype=float).ravel()
    if x.size != f.size:
        raise IdentificationError(
            f"{owner}: displacement ({x.size}) and force ({f.size})", "expected equal lengths"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(f))):
        raise IdentificationError(f"{owner}: displacement and force", "expected finite numbers")
    if x.size == 0 or float(np.ptp(x)) == 0.0:
        raise IdentificationError(
            f"{owner}: displacement", "no motion: expected the load to move from rest"
        )
    return x - x[0], f


def turning_points(displacement: ArrayLike, threshold: float | None = None) -> NDArray[np.intp]:
    """Indices of the record's start, its major turning points and its end, in order.

    A turning point is an extreme of the displacement after which the motion comes back by
    more than ``threshold`` [m] (default :data:`REVERSAL_FRACTION` of the peak-to-peak
    displacement), so that noise and dither do not count."""
    x = np.asarray(displacement, dtype=float)
    if threshold is None:
        threshold = REVERSAL_FRACTION * float(np.ptp(x))
    turns = [0]
    hi = lo = 0  # indices of the running max and min since the last turn
    direction = 0.0
    for i, xi in enumerate(x.tolist()):
        if xi > x[hi]:
            hi = i
        if xi < x[lo]:
            lo = i
        if direction >= 0.0 and x[hi] - xi > threshold and (direction > 0.0 or hi > 0):
            turns.append(hi)
            direction, lo = -1.0, i
        elif direction <= 0.0 and xi - x[lo] > threshold and (direction < 0.0 or lo > 0):
            turns.append(lo)
            direction, hi = 1.0, i
    if turns[-1] != x.size - 1:
        turns.append(x.size - 1)
    return np.asarray(sorted(set(turns)), dtype=np.intp)


def split_loop(displacement: ArrayLike) -> tuple[float, int, int | None]:
    """Where a presliding loop turns: (direction, end of the virgin curve, first reversal).

    direction: +1 or -1, the sign of the virgin motion; end: the index of the virgin curve's
    extreme displacement, its last sample (the first turning point of :func:`turning_points`);
    reversal: the index of the sample after it (the reversal curve's first), or None when the
    record never turns back."""
    x = np.asarray(displacement, dtype=float)
    x = x - x[0]
    turns = turning_points(x)
    if turns.size <= 2:
        end = int(np.argmax(np.abs(x)))
        direction = 1.0 if x[end] >= 0.0 else -1.0
        return direction, int(np.argmax(direction * x)), None
    end = int(turns[1])
    direction = 1.0 if x[end] >= 0.0 else -1.0
    return direction, end, end + 1


def _condense(
    x: FloatArray, f: FloatArray, turns: NDArray[np.intp], per_segment: int
) -> tuple[FloatArray, FloatArray]:
    """The record averaged in displacement bins along each branch between turning points
    (bin edges spaced geometrically from the branch's start, where presliding curves are
    steepest, and linearly beyond), each turning point kept as it is. The Maxwell-slip model is
    rate-independent, so it runs the same on the condensed history; averaging takes the noise
    down."""
    xs: list[FloatArray] = [x[:1]]
    fs: list[FloatArray] = [f[:1]]
    for a, b in zip(turns[:-1].tolist(), turns[1:].tolist(), strict=True):
        if b <= a:
            continue
        seg_x, seg_f = x[a + 1 : b + 1], f[a + 1 : b + 1]
        sign = 1.0 if x[b] >= x[a] else -1.0
        d = sign * (seg_x - x[a])
        span = float(d.max())
        if span <= 0.0 or seg_x.size <= per_segment:
            xs.append(seg_x)
            fs.append(seg_f)
            continue
        half = per_segment // 2
        edges = np.unique(
            np.concatenate([np.geomspace(span * 1e-3, span, half), np.linspace(0.0, span, half)])
        )
        index = np.searchsorted(edges, d, side="left")
        counts = np.bincount(index, minlength=edges.size + 1)
        used = counts > 0
        mean_x = np.bincount(index, seg_x, edges.size + 1)[used] / counts[used]
        mean_f = np.bincount(index, seg_f, edges.size + 1)[used] / counts[used]
        order = np.argsort(sign * mean_x)
        xs.extend([mean_x[order][:-1], seg_x[-1:]])  # the turning point itself ends the branch
        fs.extend([mean_f[order][:-1], seg_f[-1:]])
    return np.concatenate(xs), np.concatenate(fs)


def _virgin(
    x: FloatArray, f: FloatArray, owner: str
) -> tuple[float, FloatArray, FloatArray, int | None]:
    """The virgin curve in its own direction (displacement and force >= 0 ideally)."""
    direction, end, reversal = split_loop(x)
    xv = direction * x[: end + 1]
    fv = direction * f[: end + 1]
    if fv[-1] - fv[0] <= 0.0:
        raise IdentificationError(
            f"{owner}: virgin curve",
            "the force does not rise with the displacement: expected a presliding loop from rest",
        )
    # monotone within noise: bin by displacement, the bins' mean force must not wander
    bins = max(4, min(40, xv.size // 5))
    edges = np.linspace(0.0, float(xv.max()), bins + 1)
    index = np.clip(np.searchsorted(edges, xv, side="right") - 1, 0, bins - 1)
    counts = np.bincount(index, minlength=bins)
    sums = np.bincount(index, weights=fv, minlength=bins)
    means = sums[counts > 0] / counts[counts > 0]
    rise = float(means[-1] - means[0])
    wander = float(np.abs(np.diff(means)).sum())
    if rise <= 0.0 or wander > 1.5 * rise:
        raise IdentificationError(
            f"{owner}: virgin curve",
            f"the force wanders {wander:.3g} N for a rise of {rise:.3g} N: expected a force "
            "rising monotonically (within noise) with the displacement",
        )
    return direction, xv, fv, reversal


def _hinges(x: FloatArray, breakpoints: FloatArray) -> FloatArray:
    """Columns min(x, d_j): the virgin curve is their combination with weights k_j."""
    return np.minimum(x[:, None], breakpoints[None, :])


def _construction(
    xv: FloatArray, fv: FloatArray, elements: int
) -> tuple[FloatArray, FloatArray, float]:
    """002 appendix C on the virgin curve, automated: the best piecewise-linear approximation
    F = sum_j k_j min(x, d_j) with N breakpoints d_j in (0, x_end] (for given breakpoints the
    slopes k_j >= 0 by non-negative least squares). The breakpoints are placed one by one where
    they help most, then moved one at a time over a grid of candidates (log-spaced from 1e-3 of
    the curve's end, and linear) until none moves, then polished by Nelder-Mead over their
    logarithms. k_j are the slope drops, W_j = k_j d_j. An element that saturates beyond the
    data is set to saturate at the curve's end (the smallest W consistent with it); elements
    the curve does not need (k_j = 0) are left out."""
    x_end = float(xv.max())
    candidates = np.unique(
        np.concatenate([np.geomspace(x_end * 1e-3, x_end, 90), np.linspace(0.0, x_end, 31)[1:]])
    )
    columns = np.minimum(xv[:, None], candidates[None, :])

    def cost_of(chosen: list[int]) -> float:
        _, r = optimize.nnls(columns[:, chosen], fv)
        return float(r)

    chosen: list[int] = []
    for _ in range(elements):
        free = [c for c in range(candidates.size) if c not in chosen]
        chosen.append(min(free, key=lambda c: cost_of([*chosen, c])))
    best = cost_of(chosen)
    for _ in range(10):
        moved = False
        for j in range(elements):
            others = chosen[:j] + chosen[j + 1 :]
            free = [c for c in range(candidates.size) if c not in others]
            c = min(free, key=lambda c: cost_of([*others[:j], c, *others[j:]]))
            cost = cost_of([*others[:j], c, *others[j:]])
            if cost < best * (1.0 - 1e-9) and c != chosen[j]:
                chosen[j], best, moved = c, cost, True
        if not moved:
            break
    lo, hi = math.log(x_end * 1e-4), math.log(x_end)

    def breakpoints(u: FloatArray) -> FloatArray:
        return np.exp(np.clip(u, lo, hi))

    def polish_cost(u: FloatArray) -> float:
        _, r = optimize.nnls(_hinges(xv, breakpoints(u)), fv)
        return float(r)

    polish = optimize.minimize(
        polish_cost,
        np.log(candidates[chosen]),
        method="Nelder-Mead",
        options={"xatol": 1e-4, "fatol": 1e-12, "maxiter": 2000},
    )
    d = breakpoints(polish.x)
    k, residual = optimize.nnls(_hinges(xv, d), fv)
    keep = k > 0.0
    if not keep.any():
        raise IdentificationError("fit_maxwell_slip: virgin curve", "no positive stiffness fits it")
    return k[keep], k[keep] * d[keep], float(residual)


def fit_maxwell_slip(
    displacement: ArrayLike,
    force: ArrayLike,
    elements: int = 4,
    method: str = "construction",
    *,
    quantisation: float | None = None,
) -> MaxwellSlipFit:
    """Fit ``elements`` Maxwell-slip elements to a presliding loop (see the module docstring).

    displacement [m] of the load from rest, force [N], in time order, starting at rest in the
    virgin state. "construction": 002 appendix C on the virgin curve (:func:`_construction`);
    "least-squares": scipy's least_squares on the whole loop (log k_i and log W_i, so all
    positive) from the construction, simulating the model along the measured displacement.

    quantisation: the encoder's resolution q [m] when the displacement is read in counts
    (:func:`_fit_quantised`): the construction then runs on the virgin curve's count
    crossings, the least squares on the whole loop in force (the excitation), both judged by
    the quantisation-aware residual; elements that saturate within one count are lumped.

    :raises IdentificationError: no motion, too few samples, a virgin curve whose force does
        not rise monotonically, no reversal (least-squares), an unknown method.
    """
    owner = "fit_maxwell_slip"
    if method not in METHODS:
        raise IdentificationError(f"{owner}: method {method!r}", f"expected one of {METHODS}")
    if elements < 1:
        raise IdentificationError(f"{owner}: elements = {elements}", "expected at least 1")
    x, f = _arrays(displacement, force, owner)
    if quantisation is not None:
        return _fit_quantised(x, f, elements, method, _resolution(quantisation, owner))
    if x.size <= 2 * elements:
        raise IdentificationError(
            f"{owner}: {x.size} samples",
            f"expected more than the {2 * elements} parameters of {elements} elements",
        )
    direction, xv, fv, reversal = _virgin(x, f, owner)
    distinct = np.unique(xv).size
    if distinct <= 2 * elements:
        raise IdentificationError(
            f"{owner}: virgin curve with {distinct} distinct displacements",
            f"expected more than {2 * elements} for {elements} elements",
        )
    virgin_x, virgin_f = _condense(xv, fv, np.array([0, xv.size - 1]), _BINS)
    k, w, _ = _construction(virgin_x, virgin_f, elements)
    force_range = float(np.ptp(f))
    if method == "least-squares":
        if reversal is None:
            raise IdentificationError(
                f"{owner}: the loop has no reversal",
                "least squares on the whole loop needs the motion to turn back after the "
                "virgin curve",
            )
        k, w = _least_squares(x, f, direction, k, w)
    order = np.argsort(w / k)
    fit = MaxwellSlipFit(
        tuple(float(v) for v in k[order]),
        tuple(float(v) for v in w[order]),
        method,
        0.0,
        force_range,
        direction,
    )
    model = direction * fit.forces(direction * x)
    residual = float(np.sqrt(np.mean((model - f) ** 2))) / force_range
    return MaxwellSlipFit(
        fit.stiffnesses, fit.saturation_forces, method, residual, force_range, direction
    )


def _least_squares(
    x: FloatArray, f: FloatArray, direction: float, k: FloatArray, w: FloatArray
) -> tuple[FloatArray, FloatArray]:
    xs, fs = _condense(direction * x, direction * f, turning_points(x), _BINS)
    n = k.size
    scale = float(np.ptp(f))

    def residuals(p: FloatArray) -> FloatArray:
        trial = MaxwellSlipFit(tuple(np.exp(p[:n])), tuple(np.exp(p[n:])), "", 0.0, scale)
        return (trial.forces(xs) - fs) / scale

    p0 = np.log(np.concatenate([k, w]))
    result = optimize.least_squares(residuals, p0, x_scale=1.0, diff_step=1e-4, max_nfev=200)
    return np.exp(result.x[:n]), np.exp(result.x[n:])


def initial_stiffness(
    displacement: ArrayLike, force: ArrayLike, *, quantisation: float | None = None
) -> float:
    """The slope [N/m] at the start of the virgin curve (LuGre's sigma0, GMS's sum k_i).

    quantisation: the encoder's resolution q [m] when the displacement is read in counts;
    the slope at rest is then below what the encoder resolves (on the HapticMaster the first
    count comes at half the break-away force), and the value returned is LuGre's sigma0 of
    the LuGre loop that fits the record best (:func:`fit_lugre_loop`): the initial slope of
    LuGre's own presliding curve at the scale the encoder resolves.

    Fitted as F - F0 = s x + b x^2 (least squares; the quadratic term takes up the curve's
    bending) over the virgin samples up to the first one whose force reaches
    :data:`INITIAL_FRACTION` (20 %) of the virgin curve's peak force; s is returned.

    :raises IdentificationError: no motion, a virgin curve that does not rise, fewer than 3
        samples in that first part.
    """
    owner = "initial_stiffness"
    if quantisation is not None:
        return fit_lugre_loop(displacement, force, quantisation).sigma0
    x, f = _arrays(displacement, force, owner)
    _, xv, fv, _ = _virgin(x, f, owner)
    fv = fv - fv[0]
    reach = np.nonzero(fv >= INITIAL_FRACTION * fv.max())[0]
    stop = int(reach[0]) if reach.size else xv.size - 1
    if stop + 1 < 3:
        raise IdentificationError(
            f"{owner}: the first {INITIAL_FRACTION:.0%} of the virgin curve has {stop + 1} samples",
            "expected at least 3 (sample faster or ramp the force slower)",
        )
    xs, fs = xv[: stop + 1], fv[: stop + 1]
    basis = np.column_stack([xs, xs**2])
    (slope, _), *_ = np.linalg.lstsq(basis, fs, rcond=None)
    if not slope > 0.0:
        raise IdentificationError(f"{owner}: virgin curve", "expected a positive initial slope")
    return float(slope)


def presliding_displacement(
    displacement: ArrayLike,
    force: ArrayLike,
    fraction: float = 0.95,
    *,
    branch: Literal["virgin", "reversal", "loop"] = "virgin",
    quantisation: float | None = None,
) -> float:
    """The presliding displacement [m].

    "loop" (002 section 5.3's): the displacement across the loop, reversal to reversal (the
    record's extremes after the first reversal). With ``quantisation`` (the encoder's q [m])
    the virgin curve is read at its count crossings (:func:`_crossings`) instead of between
    samples; the loop's width is known within one count.

    "virgin": the displacement from rest at which the virgin curve first reaches ``fraction``
    of its final force (the force at its extreme displacement), linearly interpolated between
    samples. "reversal": the displacement from the first reversal point at which the reversal
    curve has covered ``fraction`` of its force swing (from the force at the reversal to the
    force at the branch's far extreme); by the Masing rule about twice the virgin one.

    :raises IdentificationError: no motion, a virgin curve that does not rise, no reversal
        (for "reversal"), ``fraction`` outside (0, 1).
    """
    owner = "presliding_displacement"
    if not 0.0 < fraction < 1.0:
        raise IdentificationError(f"{owner}: fraction = {fraction!r}", "expected 0 < fraction < 1")
    x, f = _arrays(displacement, force, owner)
    if branch == "loop":
        turns = turning_points(x)
        if turns.size <= 2:
            raise IdentificationError(
                f"{owner}: the loop has no reversal", "expected one for 'loop'"
            )
        return float(np.ptp(x[turns[1] :]))
    if quantisation is not None and branch == "virgin":
        _, xs, fs = _crossings(x, f, _resolution(quantisation, owner), owner)
        return _crossing(xs, fs, fraction)
    direction, xv, fv, reversal = _virgin(x, f, owner)
    if branch == "virgin":
        return _crossing(xv - xv[0], fv - fv[0], fraction)
    if reversal is None:
        raise IdentificationError(
            f"{owner}: the loop has no reversal", "expected one for 'reversal'"
        )
    end = len(xv) - 1
    rest = -direction * x[end:]
    far = int(np.argmax(rest))
    xr = rest[: far + 1] - rest[0]
    fr = -direction * f[end : end + far + 1]
    return _crossing(xr, fr - fr[0], fraction)


def _crossing(x: FloatArray, f: FloatArray, fraction: float) -> float:
    level = fraction * float(f[-1])
    above = np.nonzero(f >= level)[0]
    i = int(above[0])
    if i == 0:
        return 0.0
    f0, f1 = float(f[i - 1]), float(f[i])
    return float(x[i - 1] + (x[i] - x[i - 1]) * (level - f0) / (f1 - f0))


@dataclass(frozen=True)
class SincFit:
    """000's sinc build-up after a velocity reversal: amplitude A0 [N] (the Coulomb level),
    presliding_displacement x_s [m], residual: RMS force residual / force range [-]."""

    amplitude: float
    presliding_displacement: float
    residual: float

    def forces(self, displacement: ArrayLike) -> FloatArray:
        """u = A0 (2 sinc(pi sqrt(x / xs) - pi) - 1) [N] at the displacements x [m] since the
        reversal (in the new direction of motion)."""
        x = np.asarray(displacement, dtype=float)
        xs = self.presliding_displacement
        shape = np.fromiter((sinc_shape(v, xs) for v in x.ravel().tolist()), float, x.size)
        return self.amplitude * (2.0 * shape.reshape(x.shape) - 1.0)


_SINC_HALF: Final = (1.0 - 1.8954942670339809 / math.pi) ** 2
"""x / xs where the sinc build-up crosses zero (sinc(t) = 1/2 at t = -1.895...)."""


def fit_sinc(
    displacement: ArrayLike, force: ArrayLike, *, quantisation: float | None = None
) -> SincFit:
    """Fit 000's u = 2 A0 sinc(pi sqrt(x / xs) - pi) - A0 to the force after a velocity reversal.

    displacement [m] in time order from the reversal point (the first sample; the direction of
    motion is taken from the net displacement, the force is read in that direction), force [N],
    which builds up from about -A0 to +A0. Least squares (scipy) on A0 and xs, both positive,
    started from the peak force and the zero crossing.

    quantisation: the encoder's resolution q [m] when the displacement is read in counts: the
    residual is then the quantisation-aware one (the reversal point's phase within its count
    fitted too), the displacement since the reversal known within a count.

    :raises IdentificationError: no motion, fewer than 5 samples, a force that does not change
        sign along the build-up.
    """
    owner = "fit_sinc"
    x, f = _arrays(displacement, force, owner)
    if quantisation is not None:
        return _fit_sinc_quantised(x, f, _resolution(quantisation, owner), owner)
    if x.size < 5:
        raise IdentificationError(f"{owner}: {x.size} samples", "expected at least 5")
    direction = 1.0 if x[-1] >= 0.0 else -1.0
    xd, fd = direction * x, direction * f
    crossing = np.nonzero((fd[:-1] < 0.0) & (fd[1:] >= 0.0))[0]
    if crossing.size == 0 or not fd.max() > 0.0:
        raise IdentificationError(
            f"{owner}: the force after the reversal",
            "does not change sign: expected a build-up from about -A0 to +A0",
        )
    amplitude0 = 0.5 * float(fd.max() - fd.min())
    xs0 = max(float(xd[crossing[0] + 1]), float(np.ptp(xd)) * 1e-3) / _SINC_HALF
    scale = float(np.ptp(f))

    def residuals(p: FloatArray) -> FloatArray:
        trial = SincFit(float(p[0]), float(p[1]), 0.0)
        return (trial.forces(xd) - fd) / scale

    result = optimize.least_squares(
        residuals,
        [amplitude0, xs0],
        bounds=([0.0, xs0 * 1e-3], [np.inf, np.inf]),
        x_scale=[amplitude0, xs0],
    )
    amplitude, xs = float(result.x[0]), float(result.x[1])
    rms = float(np.sqrt(np.mean(result.fun**2)))
    return SincFit(amplitude, xs, rms)


# -- quantised records: the encoder's counts ---------------------------------------------------

_SAMPLES: Final = 2500
"""The quantised least squares see about this many samples (every n-th; the residual: all)."""
HOLD: Final = 1.01
"""A model of a presliding loop holds its peak force: sum W >= this times the peak (a file's
GMS elements without a measured break-away slip together there)."""


def _resolution(quantisation: float, owner: str) -> float:
    q = float(quantisation)
    if not (math.isfinite(q) and q > 0.0):
        raise IdentificationError(
            f"{owner}: quantisation = {quantisation!r}", "expected an encoder resolution > 0 m"
        )
    return q


def _crossings(x: FloatArray, f: FloatArray, q: float, owner: str) -> tuple[FloatArray, ...]:
    """The virgin curve read at its count crossings: the first sample at each new count (in
    the virgin direction, up to the first force turning point) gives the point (boundary
    (n - 1/2) q, its force), with the rest point (0, 0) first; direction, points x, F."""
    turns = pb.force_turns(f)
    end = turns[1] if len(turns) > 2 else f.size - 1
    direction = 1.0 if f[end] >= 0.0 else -1.0
    counts = np.round(direction * x[: end + 1] / q).astype(int)
    reached = np.maximum.accumulate(counts)
    new = np.nonzero(np.diff(reached) > 0)[0] + 1
    if new.size < 2:
        raise IdentificationError(
            f"{owner}: the virgin curve crosses {new.size} count(s) of {q:.3g} m",
            "expected at least 2 (raise the force amplitude towards break-away)",
        )
    xs = np.concatenate([[0.0], (reached[new] - 0.5) * q])
    fs = np.concatenate([[0.0], direction * f[new]])
    return np.array([direction]), xs, fs


def _masing_points(x: FloatArray, f: FloatArray, q: float) -> tuple[FloatArray, FloatArray]:
    """Virgin-curve points from every branch's count crossings (Masing: a branch from a
    turning point is the virgin curve doubled, F_r - F = 2 Fv(d / 2)): per branch, the first
    sample at each new count m >= 1 from the turning point's count gives ((m - 1/2) q / c,
    |F - F_r| / c), c = 1 on the virgin curve, 2 after a turning point; sorted by x, the
    rest point (0, 0) first."""
    turns = pb.force_turns(f)
    counts = np.round(x / q).astype(int)
    px: list[FloatArray] = [np.zeros(1)]
    pf: list[FloatArray] = [np.zeros(1)]
    for j, (a, b) in enumerate(itertools.pairwise(turns)):
        s = 1.0 if f[b] >= f[a] else -1.0
        c = 1.0 if j == 0 else 2.0
        m = (s * (counts[a : b + 1] - counts[a])).astype(int)
        reached = np.maximum.accumulate(m)
        new = np.nonzero(np.diff(reached) > 0)[0] + 1
        px.append((reached[new] - 0.5) * q / c)
        pf.append(s * (f[a : b + 1][new] - f[a]) / c)
    xs, fs = np.concatenate(px), np.concatenate(pf)
    order = np.argsort(xs, kind="stable")
    return xs[order], fs[order]


def _quantised_residuals(
    x: FloatArray, f: FloatArray, q: float, k: FloatArray, d: FloatArray, phase: float
) -> FloatArray:
    """Per sample the distance [N] of the force from the Maxwell-slip force over the
    displacements the sample's count allows (module :mod:`hil.identify.presliding_branches`)."""
    curve = pb.virgin_curve(k, d)
    low, high = pb.count_interval(x, q, phase)
    branches = pb.masing_branches(f, pb.virgin_inverse(k, d))
    return pb.interval_residual(
        f, pb.masing_force(low, branches, curve), pb.masing_force(high, branches, curve)
    )


def _displacement_residuals(
    x: FloatArray, f: FloatArray, q: float, k: FloatArray, d: FloatArray, phase: float
) -> FloatArray:
    """Per sample the distance [m] of the Maxwell-slip model's displacement under the
    measured force (the known input) from the displacements the sample's count allows."""
    inverse = pb.virgin_inverse(k, d)
    branches = pb.masing_branches(f, inverse)
    m = branches.factor
    model = branches.x_r + branches.direction * m * inverse(np.abs(f - branches.f_r) / m)
    low, high = pb.count_interval(x, q, phase)
    return pb.interval_residual(model, low, high)


def _fit_quantised(
    x: FloatArray, f: FloatArray, elements: int, method: str, q: float
) -> MaxwellSlipFit:
    owner = "fit_maxwell_slip"
    direction_, _, _ = _crossings(x, f, q, owner)
    direction = float(direction_[0])
    xs, fs = _masing_points(x, f, q)
    k, w, _ = _construction(xs, fs, min(elements, np.unique(xs).size - 1))
    peak = float(np.max(np.abs(f)))
    order = np.argsort(w / k)
    k, w = k[order], w[order]
    if w.sum() < HOLD * peak:  # the loop stays in presliding: the last element holds it
        w[-1] += HOLD * peak - w.sum()
    d = w / k
    phase = 0.5
    scale = float(np.ptp(f))
    if method == "least-squares":
        if len(pb.force_turns(f)) <= 2:
            raise IdentificationError(
                f"{owner}: the loop has no reversal",
                "least squares on the whole loop needs the force to turn back",
            )
        k, d, phase = _quantised_least_squares(x, f, q, k, d, scale)
    order = np.argsort(d)
    k, d = k[order], d[order]
    w = k * d
    residual = float(np.sqrt(np.mean(_quantised_residuals(x, f, q, k, d, phase) ** 2))) / scale
    counts = float(np.sqrt(np.mean(_displacement_residuals(x, f, q, k, d, phase) ** 2))) / q
    # elements saturating within one count are one element to the encoder: lump them
    below = d < q
    lumped = int(below.sum())
    bound = 0.0
    if lumped >= 2 or (lumped == 1 and k.size > 1):
        w_lump = float(w[below].sum())
        k_lump = max(float(k[below].sum()), w_lump / q)
        k = np.concatenate([[k_lump], k[~below]])
        w = np.concatenate([[w_lump], w[~below]])
        bound = w_lump / q
    elif lumped == 1:
        bound = float(w[0]) / q
    return MaxwellSlipFit(
        tuple(float(v) for v in k), tuple(float(v) for v in w), method, residual, scale,
        direction, q, lumped, bound, counts,
    )  # fmt: skip


def _quantised_least_squares(
    x: FloatArray, f: FloatArray, q: float, k: FloatArray, d: FloatArray, scale: float
) -> tuple[FloatArray, FloatArray, float]:
    """Least squares on log k_i, log d_i and the rest point's phase within its count over the
    whole loop (:data:`_SAMPLES` samples), in two stages: the model's displacement under the
    measured force against the counts (:func:`_displacement_residuals`: smooth in the
    parameters, it finds the basin), then, from there, the force against the model's force
    over each count (:func:`_quantised_residuals`, the residual reported: where a branch is
    steep, a displacement a fraction of a count off is a large force); the better of the two
    by that residual."""
    step = max(1, x.size // _SAMPLES)
    xs, fs = x[::step], f[::step]
    n = k.size

    peak = float(np.max(np.abs(f)))
    span = float(np.ptp(x)) + q

    def held(k: FloatArray, d: FloatArray, size: int) -> list[float]:
        """A model that would slide at the loop's peak force, penalised."""
        return [max(HOLD * peak - float(k.dot(d)), 0.0) * math.sqrt(size) / scale]

    def in_counts(p: FloatArray) -> FloatArray:
        k, d = np.exp(p[:n]), np.exp(p[n : 2 * n])
        r = _displacement_residuals(xs, fs, q, k, d, p[-1]) / span
        return np.concatenate([r, held(k, d, r.size)])

    def in_force(p: FloatArray) -> FloatArray:
        k, d = np.exp(p[:n]), np.exp(p[n : 2 * n])
        r = _quantised_residuals(xs, fs, q, k, d, p[-1]) / scale
        return np.concatenate([r, held(k, d, r.size)])

    p0 = np.concatenate([np.log(k), np.log(d), [0.5]])
    lower = np.concatenate([np.full(n, math.log(1e2)), np.full(n, math.log(q * 1e-3)), [0.0]])
    upper = np.concatenate([np.full(n, math.log(1e11)), np.full(n, math.log(span * 10)), [1.0]])
    first = _minimise(in_counts, p0, lower, upper)
    second = _minimise(in_force, first, lower, upper)
    p = min((first, second), key=lambda p: float(np.sum(in_force(p) ** 2)))
    return np.exp(p[:n]), np.exp(p[n : 2 * n]), float(p[-1])


@dataclass(frozen=True)
class LuGreLoopFit:
    """LuGre's quasi-static presliding loop fitted to a record: sigma0 [N/m] (the initial
    slope), level = g(0) [N] (the force its presliding curves approach), residual (the
    quantisation-aware RMS over the force range) [-], phase: the rest point within its count."""

    sigma0: float
    level: float
    residual: float
    phase: float


def fit_lugre_loop(displacement: ArrayLike, force: ArrayLike, quantisation: float) -> LuGreLoopFit:
    """Fit LuGre's presliding loop (F = sigma0 z, dz/dx = 1 - sigma0 z sign(dx) / g(0)) to the
    loop after the first reversal, read through an encoder of resolution ``quantisation`` [m],
    in force: sigma0, g(0) and the rest point's phase within its count by scipy's least
    squares on the quantisation-aware residual, the model started at the first reversal (its
    displacement the middle of the counts it allows), from the secant stiffness at the virgin
    curve's first count crossing. Not the virgin curve: LuGre has no Masing memory, its virgin
    curve from rest reaches only about half a reversal curve's travel, so a fit of both would
    fit neither; a compensator meets the reversals.

    :raises IdentificationError: no motion, a virgin curve crossing fewer than 2 counts, no
        reversal.
    """
    owner = "fit_lugre_loop"
    x, f = _arrays(displacement, force, owner)
    q = _resolution(quantisation, owner)
    _, xs, fs = _crossings(x, f, q, owner)
    turns = pb.force_turns(f)
    if len(turns) <= 2:
        raise IdentificationError(
            f"{owner}: the loop has no reversal", "expected the force to turn"
        )
    first = turns[1]
    xl, fl = x[first:], f[first:]
    peak = float(np.max(np.abs(f)))
    scale = float(np.ptp(fl))
    sigma_start = float(fs[1] / xs[1])
    step = max(1, xl.size // _SAMPLES)
    xd, fd = xl[::step], fl[::step]
    count = float(np.round(xl[0] / q))

    def residual_of(p: FloatArray, xx: FloatArray, ff: FloatArray) -> FloatArray:
        sigma0, level, phase = math.exp(p[0]), math.exp(p[1]), float(p[2])
        start = ((count + 0.5 - phase) * q, float(ff[0]))
        low, high = pb.count_interval(xx, q, phase)
        branches = pb.lugre_branches(ff, sigma0, level, start)
        return pb.interval_residual(
            ff, pb.lugre_force(low, branches, sigma0, level),
            pb.lugre_force(high, branches, sigma0, level),
        )  # fmt: skip

    p0 = np.array([math.log(sigma_start), math.log(peak * 1.1), 0.5])
    lower = np.array([math.log(1e2), math.log(peak * (1.0 + 1e-6)), 0.0])
    upper = np.array([math.log(1e11), math.log(peak * 20.0), 1.0])
    p = _minimise(lambda p: residual_of(p, xd, fd) / scale, p0, lower, upper)
    rms = float(np.sqrt(np.mean(residual_of(p, xl, fl) ** 2))) / scale
    return LuGreLoopFit(math.exp(p[0]), math.exp(p[1]), rms, float(p[2]))


def _sinc_forces(d: FloatArray, amplitude: float, xs: float) -> FloatArray:
    """:meth:`SincFit.forces` vectorised: sinc_shape(d, xs) = sinc(pi sqrt(d / xs) - pi)."""
    shape = np.sinc(np.sqrt(np.clip(d / xs, 0.0, 1.0)) - 1.0)
    out: FloatArray = amplitude * (2.0 * shape - 1.0)
    return out


def _fit_sinc_quantised(x: FloatArray, f: FloatArray, q: float, owner: str) -> SincFit:
    if x.size < 5:
        raise IdentificationError(f"{owner}: {x.size} samples", "expected at least 5")
    direction = 1.0 if x[-1] >= 0.0 else -1.0
    xd, fd = direction * x, direction * f
    if not (fd.min() < 0.0 < fd.max()):
        raise IdentificationError(
            f"{owner}: the force after the reversal",
            "does not change sign: expected a build-up from about -A0 to +A0",
        )
    amplitude0 = 0.5 * float(fd.max() - fd.min())
    xs0 = max(float(np.ptp(xd)), q)
    scale = float(np.ptp(f))
    step = max(1, xd.size // 3000)

    def residual_of(p: FloatArray, xx: FloatArray, ff: FloatArray) -> FloatArray:
        low, high = pb.count_interval(xx, q, float(p[2]))
        return pb.interval_residual(
            ff, _sinc_forces(low, p[0], p[1]), _sinc_forces(high, p[0], p[1])
        )

    p = _minimise(
        lambda p: residual_of(p, xd[::step], fd[::step]) / scale,
        np.array([amplitude0, xs0, 0.5]),
        np.array([0.0, q * 1e-2, 0.0]),
        np.array([4.0 * amplitude0, 100.0 * xs0, 1.0]),
    )
    rms = float(np.sqrt(np.mean(residual_of(p, xd, fd) ** 2))) / scale
    return SincFit(float(p[0]), float(p[1]), rms)


def _minimise(
    residuals: Callable[[FloatArray], FloatArray],
    start: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
) -> FloatArray:
    """The least-squares parameters within bounds: the sum of squared residuals minimised by
    Powell's derivative-free method (scipy), twice (the second from the first's end). The
    quantisation-aware residual is flat inside each count's interval, which stops
    gradient-based least squares early (the bounds clip the parameters: scipy's bounded
    Powell line search leaves the start's basin)."""
    p = np.clip(np.asarray(start, dtype=float), lower, upper)

    def cost(v: FloatArray) -> float:
        return float(np.sum(residuals(np.clip(v, lower, upper)) ** 2))

    for _ in range(2):
        result = optimize.minimize(
            cost, p, method="Powell", options={"maxfev": 1500, "xtol": 1e-4, "ftol": 1e-9}
        )
        p = np.clip(np.asarray(result.x, dtype=float), lower, upper)
    out: FloatArray = p
    return out
