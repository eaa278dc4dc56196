"""002 5.2's break-away forces from open-loop force ramps.

A ramp is a run of cycles whose excitation force (``u_extra``) is not 0, in one direction
(its sign). Its break-away force is defined here as the applied force (``u_sent``) at the
first cycle at which the axis has moved more than ``threshold`` (default 2e-4 m, beyond 002's
presliding displacement of about 1.5e-4 m, so that the motion is gross sliding, not the
presliding springs) in the ramp's direction from where it stood when the ramp began.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hil.identify.errors import IdentificationError

__all__ = ["DEFAULT_THRESHOLD", "BreakawayFit", "BreakawayRamp", "fit_breakaway", "ramps"]

DEFAULT_THRESHOLD = 2e-4
"""m: the travel from the ramp's start that marks gross sliding."""


@dataclass(frozen=True)
class BreakawayRamp:
    """One ramp: ``direction`` (+1/-1), its sample indices [first, end), where it started
    [m], and its break-away: time [s], force [N, magnitude] and sample index."""

    direction: int
    first: int
    end: int
    position: float
    time: float
    force: float
    index: int


@dataclass(frozen=True)
class BreakawayFit:
    """The ramps and their statistics per direction (``positive``/``negative``) and over all:
    mean, standard deviation, min, max [N]."""

    ramps: tuple[BreakawayRamp, ...]
    statistics: dict[str, dict[str, float]]


def ramps(excitation: ArrayLike) -> list[tuple[int, int, int]]:
    """(first, end, direction) of every run of samples with a non-zero excitation of one sign."""
    w = np.asarray(excitation, dtype=float)
    sign = np.sign(w).astype(int)
    out: list[tuple[int, int, int]] = []
    i, n = 0, len(w)
    while i < n:
        if sign[i] == 0:
            i += 1
            continue
        j = i
        while j < n and sign[j] == sign[i]:
            j += 1
        out.append((i, j, int(sign[i])))
        i = j
    return out


def _stats(forces: list[float]) -> dict[str, float]:
    f = np.asarray(forces, dtype=float)
    return {"mean": float(f.mean()), "std": float(f.std(ddof=1)) if len(f) > 1 else 0.0,
            "min": float(f.min()), "max": float(f.max()), "count": float(len(f))}  # fmt: skip


def fit_breakaway(
    t: ArrayLike, position: ArrayLike, force: ArrayLike, excitation: ArrayLike,
    threshold: float = DEFAULT_THRESHOLD,
) -> BreakawayFit:  # fmt: skip
    """The break-away force of every ramp in a record (SI arrays, one sample per cycle).

    :raises IdentificationError: no ramp, a ramp that did not break the axis away (no motion:
        its top force was too low), ramps in one direction only.
    """
    tt = np.asarray(t, dtype=float)
    x = np.asarray(position, dtype=float)
    f = np.asarray(force, dtype=float)
    found = ramps(excitation)
    if not found:
        raise IdentificationError(
            "break-away", "force ramps in the record (u_extra), got none: run it with ramps"
        )
    out: list[BreakawayRamp] = []
    for first, end, direction in found:
        travel = (x[first:end] - x[first]) * direction
        moved = np.nonzero(travel > threshold)[0]
        if not len(moved):
            raise IdentificationError(
                "break-away", f"no motion in the ramp at t = {tt[first]:.2f} s (the axis moved "
                f"{travel.max():.3g} m, break-away needs {threshold:g} m; its top force "
                f"{np.abs(f[first:end]).max():.1f} N is too low: raise the ramp's level)",
            )  # fmt: skip
        k = first + int(moved[0])
        out.append(BreakawayRamp(direction, first, end, float(x[first]), float(tt[k]),
                                 float(abs(f[k])), k))  # fmt: skip
    directions = {r.direction for r in out}
    if directions != {1, -1}:
        raise IdentificationError(
            "break-away", "ramps in both directions, got the "
            f"{'positive' if 1 in directions else 'negative'} direction only",
        )  # fmt: skip
    statistics = {
        "positive": _stats([r.force for r in out if r.direction > 0]),
        "negative": _stats([r.force for r in out if r.direction < 0]),
        "all": _stats([r.force for r in out]),
    }
    return BreakawayFit(tuple(out), statistics)
