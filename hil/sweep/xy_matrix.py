"""001's circle matrix beside the document: the quadrant glitches of a 30 mm circle at 2, 3 and
4 mm/s without friction feedforward and with static, GMS and static+GMS feedforward (N. A.
Rafan, Z. Jamaludin, T. H. Chiew, L. Abdullah, M. N. Maslan, "Contour error analysis of
precise positioning for ball screw driven stage using friction model feedforward", Procedia
CIRP 26, 2015, Table 6; its contour RMSE from Table 5, as far as the printed table reads).

Each row is a shipped trial ``xy-circle-{2,3,4}mmps-{none,static,gms,static-gms}`` on the
emulated ``xy-stage``; the figures are :mod:`hil.analysis.contour`'s (glitch: the peak radial
error within +-5 deg of each reversal; contour RMSE over the recorded path). The checks are
001's findings, stated as inequalities:

* glitches grow with feed without feedforward (the mean of the four glitches, 2 < 3 < 4 mm/s);
* static feedforward reduces them most (at every feed its mean glitch is the lowest);
* the reduction by static feedforward (1 - mean static / mean none) is largest at 2 mm/s;
* the contour RMSE changes far less than the glitches: its largest relative change over the
  matrix is below half the largest relative change of the mean glitch;
* without feedforward at 2 mm/s every glitch is within x3 of 001's.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

from hil.analysis.contour import QUADRANT_ANGLES_DEG
from hil.sweep.matrix import Check, DocumentRow, MatrixResult, cell, layout

__all__ = ["XY_ROWS", "check_xy", "xy_json", "xy_table"]

FEEDS_MM_S = (2, 3, 4)
STRATEGIES = {
    "none": "no feedforward",
    "static": "static",
    "gms": "GMS",
    "static-gms": "static+GMS",
}

GLITCHES_MM: Mapping[tuple[int, str], tuple[float, float, float, float]] = {
    (2, "none"): (0.00308, 0.00181, 0.001098, 0.0009279),
    (2, "static"): (0.00245, 0.00127, 0.00083, 0.00032),
    (2, "gms"): (0.003364, 0.002389, 0.001045, 0.001051),
    (2, "static-gms"): (0.002896, 0.001747, 0.000872, 0.000707),
    (3, "none"): (0.003975, 0.002579, 0.001098, 0.001425),
    (3, "static"): (0.00242, 0.00175, 0.0026, 0.00056),
    (3, "gms"): (0.003426, 0.002619, 0.002265, 0.00175),
    (3, "static-gms"): (0.002387, 0.002008, 0.002566, 0.000906),
    (4, "none"): (0.005156, 0.003193, 0.001807, 0.001864),
    (4, "static"): (0.00378, 0.00234, 0.00248, 0.00125),
    (4, "gms"): (0.005557, 0.002853, 0.001937, 0.002276),
    (4, "static-gms"): (0.003557, 0.002287, 0.002669, 0.001445),
}
"""001 Table 6: quadrant glitch magnitudes [mm] at 0, 90, 180, 270 deg."""

RMSE_MM: Mapping[tuple[int, str], float] = {
    (2, "none"): 0.0006496, (2, "static"): 0.000806, (2, "gms"): 0.0008901,
    (2, "static-gms"): 0.0007961, (3, "none"): 0.0008909, (3, "static"): 0.0009434,
    (3, "gms"): 0.000727, (3, "static-gms"): 0.0008144, (4, "none"): 0.0009551,
    (4, "static"): 0.0009754, (4, "gms"): 0.0008682, (4, "static-gms"): 0.0009522,
}  # fmt: skip
"""001 Table 5: contour error RMSE [mm] (the column as the extracted text orders it)."""

XY_ROWS: tuple[DocumentRow, ...] = tuple(
    DocumentRow(
        f"xy-circle-{feed}mmps-{key}",
        "PID",
        name,
        GLITCHES_MM[feed, key][0] * 1e3,
        experiment=f"{feed} mm/s",
    )
    for feed in FEEDS_MM_S
    for key, name in STRATEGIES.items()
)
"""One row per cell of 001's matrix; ``position_um`` is 001's glitch at 0 deg."""

MAGNITUDE_RATIO = 3.0
RMSE_SHARE = 0.5


def _key(row: DocumentRow) -> tuple[int, str]:
    """(feed [mm/s], strategy key) of a row, from its trial name."""
    feed, key = row.trial.removeprefix("xy-circle-").split("mmps-")
    return int(feed), key


def _contour(result: MatrixResult) -> Mapping[str, Any] | None:
    contour = result.metrics.get("contour")
    return contour if result.measured is not None and isinstance(contour, Mapping) else None


def glitches_um(result: MatrixResult) -> tuple[float, ...]:
    """Our four glitches [µm] (NaN where the path does not cover the window)."""
    contour = _contour(result)
    if contour is None:
        return (math.nan,) * len(QUADRANT_ANGLES_DEG)
    values = contour["quadrant_glitch_m"]
    return tuple(
        math.nan if values.get(f"{a:g}") is None else float(values[f"{a:g}"]) * 1e6
        for a in QUADRANT_ANGLES_DEG
    )


def rmse_um(result: MatrixResult) -> float:
    contour = _contour(result)
    return math.nan if contour is None else float(contour["contour_rmse_m"]) * 1e6


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


def _cells(results: Sequence[MatrixResult]) -> dict[tuple[int, str], MatrixResult]:
    return {_key(r.row): r for r in results if _contour(r) is not None}


def check_xy(results: Sequence[MatrixResult]) -> list[Check]:
    """001's findings (see the module) on our figures."""
    cells = _cells(results)
    mean = {k: _mean(glitches_um(r)) for k, r in cells.items()}
    checks: list[Check] = []
    feeds = [f for f in FEEDS_MM_S if (f, "none") in mean]
    if len(feeds) > 1:
        text = " < ".join(f"{mean[f, 'none']:.3f}" for f in feeds)
        checks.append(
            Check(
                f"without feedforward the mean glitch grows with feed ({text} µm at "
                f"{', '.join(map(str, feeds))} mm/s)",
                all(mean[a, "none"] < mean[b, "none"] for a, b in itertools.pairwise(feeds)),
            )
        )
    reductions: dict[int, float] = {}
    for feed in FEEDS_MM_S:
        present = {k: mean[feed, k] for k in STRATEGIES if (feed, k) in mean and k != "none"}
        if "static" in present and len(present) > 1:
            text = ", ".join(f"{STRATEGIES[k]} {v:.3f}" for k, v in present.items())
            checks.append(
                Check(
                    f"{feed} mm/s: static feedforward reduces the glitches most ({text} µm)",
                    all(present["static"] < v for k, v in present.items() if k != "static"),
                )
            )
        if (feed, "none") in mean and (feed, "static") in mean:
            reductions[feed] = 1.0 - mean[feed, "static"] / mean[feed, "none"]
    if len(reductions) > 1:
        low = min(reductions)
        text = ", ".join(f"{100 * v:.0f} % at {f} mm/s" for f, v in reductions.items())
        checks.append(
            Check(
                f"the reduction by static feedforward is largest at the lowest feed ({text})",
                all(reductions[low] > v for f, v in reductions.items() if f != low),
            )
        )
    glitch_change, rmse_change = 0.0, 0.0
    for (feed, key), r in cells.items():
        none = cells.get((feed, "none"))
        if key == "none" or none is None:
            continue
        glitch_change = max(glitch_change, abs(mean[feed, key] / mean[feed, "none"] - 1.0))
        rmse_change = max(rmse_change, abs(rmse_um(r) / rmse_um(none) - 1.0))
    if glitch_change > 0.0:
        checks.append(
            Check(
                f"the contour RMSE changes far less than the glitches (largest relative change "
                f"{100 * rmse_change:.0f} % against {100 * glitch_change:.0f} %, below "
                f"{RMSE_SHARE:g} of it)",
                rmse_change < RMSE_SHARE * glitch_change,
            )
        )
    lowest = cells.get((FEEDS_MM_S[0], "none"))
    if lowest is not None:
        ours = glitches_um(lowest)
        theirs = [g * 1e3 for g in GLITCHES_MM[FEEDS_MM_S[0], "none"]]
        for angle, a, b in zip(QUADRANT_ANGLES_DEG, ours, theirs, strict=True):
            if math.isnan(a):
                continue
            checks.append(
                Check(
                    f"{FEEDS_MM_S[0]} mm/s no feedforward, {angle:g}°: {a:.3f} µm within "
                    f"x{MAGNITUDE_RATIO:g} of 001's {b:.3f} µm (x{a / b:.2f})",
                    1.0 / MAGNITUDE_RATIO <= a / b <= MAGNITUDE_RATIO,
                )
            )
    return checks


def xy_table(results: Sequence[MatrixResult], *, markdown: bool = False) -> str:
    """Our glitches and contour RMSE beside 001's (µm)."""
    head = [f"{a:g}° ours/001" for a in QUADRANT_ANGLES_DEG]
    lines: list[tuple[str, ...]] = [("feed", "feedforward", *head, "RMSE ours/001", "run [s]")]
    for r in results:
        key = _key(r.row)
        theirs = GLITCHES_MM[key]
        ours = glitches_um(r)
        name = r.row.strategy + (f" (failed: {r.error})" if r.measured is None else "")
        lines.append(
            (
                r.row.experiment,
                name,
                *(f"{cell(a, '.3f')} / {b * 1e3:.3f}" for a, b in zip(ours, theirs, strict=True)),
                f"{cell(rmse_um(r), '.3f')} / {RMSE_MM[key] * 1e3:.3f}",
                f"{r.wall_time_s:.1f}",
            )
        )
    return layout(lines, markdown=markdown)


def xy_json(result: MatrixResult) -> tuple[dict[str, float | None], dict[str, float]]:
    """A row's glitches and contour RMSE in m (ours, 001's), under the same keys."""
    key = _key(result.row)
    names = [f"glitch_{a:g}_deg_m" for a in QUADRANT_ANGLES_DEG]
    ours: dict[str, float | None] = {
        n: None if math.isnan(g) else g * 1e-6
        for n, g in zip(names, glitches_um(result), strict=True)
    }
    rmse = rmse_um(result)
    ours["contour_rmse_m"] = None if math.isnan(rmse) else rmse * 1e-6
    theirs = {n: round(g * 1e-3, 12) for n, g in zip(names, GLITCHES_MM[key], strict=True)}
    theirs["contour_rmse_m"] = round(RMSE_MM[key] * 1e-3, 12)
    return ours, theirs
