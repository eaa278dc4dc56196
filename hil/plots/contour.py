"""Pictures of a circular (two-axis) test: the XY path with its radial error magnified, and the
radial error over the angle on polar axes, as circular tests are plotted (ISO 230-4 style).

Inputs are positions in m over time; the circle is given (its centre and radius: the
reference's, e.g. by :func:`fit_circle` of the reference path). The radial error of a point is
its distance from the centre minus the radius (positive outside). Paths are shown in mm, radial
errors in µm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure
from matplotlib.projections.polar import PolarAxes
from numpy.typing import ArrayLike, NDArray

from hil.analysis.contour import least_squares_circle
from hil.plots import style
from kernel.errors import ConfigError

__all__ = [
    "Circle",
    "fit_circle",
    "magnification",
    "polar_error_figure",
    "radial_error",
    "xy_path_figure",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Circle:
    """A circle in the XY plane, m."""

    x: float
    y: float
    radius: float


def _xy(x: ArrayLike, y: ArrayLike, what: str) -> tuple[FloatArray, FloatArray]:
    xs = np.asarray(x, dtype=np.float64).reshape(-1)
    ys = np.asarray(y, dtype=np.float64).reshape(-1)
    if xs.size != ys.size:
        raise ConfigError("contour", what, f"x and y of one length, got {xs.size} and {ys.size}")
    keep = np.isfinite(xs) & np.isfinite(ys)
    return xs[keep], ys[keep]


def fit_circle(x: ArrayLike, y: ArrayLike) -> Circle:
    """The least-squares circle through the points (the algebraic fit of
    :func:`hil.analysis.contour.least_squares_circle`), m; NaN samples are left out.

    :raises ConfigError: fewer than three finite points, or all on one line.
    """
    xs, ys = _xy(x, y, "path")
    if xs.size < 3:
        raise ConfigError("contour", "path", f"three points or more to fit a circle, got {xs.size}")
    centred = np.column_stack((xs - xs.mean(), ys - ys.mean(), np.ones_like(xs)))
    if np.linalg.matrix_rank(centred) < 3:
        raise ConfigError("contour", "path", "points on a circle, got points on a line")
    try:
        cx, cy, radius = least_squares_circle(xs, ys)
    except ValueError as err:  # no real radius: the points are no circle's
        raise ConfigError("contour", "path", "points on a circle, got points on a line") from err
    if not (math.isfinite(radius) and radius > 0.0):
        raise ConfigError("contour", "path", "points on a circle, got points on a line")
    return Circle(cx, cy, radius)


def radial_error(x: ArrayLike, y: ArrayLike, circle: Circle) -> tuple[FloatArray, FloatArray]:
    """Angle [rad, -pi..pi] of each point seen from the circle's centre and its radial error
    [m]: distance from the centre minus the radius (NaN samples left out)."""
    xs, ys = _xy(x, y, "path")
    dx, dy = xs - circle.x, ys - circle.y
    return np.arctan2(dy, dx), np.hypot(dx, dy) - circle.radius


def magnification(radial: ArrayLike, radius: float, share: float = 0.15) -> float:
    """A round factor (1, 2, 5 times a power of ten) that shows the largest |radial error| as
    about ``share`` of the radius; 1 when there is no error."""
    peak = float(np.nanmax(np.abs(np.asarray(radial, dtype=np.float64)), initial=0.0))
    if not (peak > 0 and radius > 0):
        return 1.0
    raw = share * radius / peak
    decade = 10.0 ** math.floor(math.log10(raw))
    return max(1.0, max(step * decade for step in (1.0, 2.0, 5.0) if step * decade <= raw))


def xy_path_figure(
    x: ArrayLike,
    y: ArrayLike,
    x_ref: ArrayLike,
    y_ref: ArrayLike,
    circle: Circle,
    *,
    scale: float | None = None,
    title: str = "",
) -> Figure:
    """The measured XY path [mm] with its radial error magnified ``scale`` times (by default
    :func:`magnification`) around the circle, beside the reference path magnified alike; the
    title (``title``, default "XY path") ends with the factor."""
    theta, radial = radial_error(x, y, circle)
    theta_ref, radial_ref = radial_error(x_ref, y_ref, circle)
    factor = magnification(radial, circle.radius) if scale is None else float(scale)
    fig, ax = style.figure((5.5, 5.5))
    to_mm = style.MILLIMETRES
    ring = np.linspace(0.0, 2.0 * math.pi, 721)
    cx, cy = circle.x * to_mm, circle.y * to_mm
    ax.plot(cx + circle.radius * to_mm * np.cos(ring), cy + circle.radius * to_mm * np.sin(ring),
            color="0.6", linewidth=0.8, linestyle="--", label="circle")  # fmt: skip
    for angle, error, colour, text in (
        (theta_ref, radial_ref, "0.3", "reference"),
        (theta, radial, style.colour(0), "measured"),
    ):
        shown = (circle.radius + factor * error) * to_mm
        ax.plot(cx + shown * np.cos(angle), cy + shown * np.sin(angle), color=colour,
                linewidth=0.9, label=text)  # fmt: skip
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title(f"{title or 'XY path'}, radial error x{factor:g}", fontsize="medium")
    return fig


def polar_error_figure(x: ArrayLike, y: ArrayLike, circle: Circle, *, title: str = "") -> Figure:
    """The radial error [µm] over the angle from the centre, on polar axes whose dashed circle
    is zero error (the radial axis starts below the smallest error)."""
    theta, radial = radial_error(x, y, circle)
    error_um = radial * style.MICROMETRES
    fig, ax = style.figure((5.5, 5.5), polar=True)
    assert isinstance(ax, PolarAxes)
    lo = float(min(error_um.min(initial=0.0), 0.0))
    hi = float(max(error_um.max(initial=0.0), 0.0))
    span = max(hi - lo, 1e-3)
    ax.set_rorigin(lo - 0.6 * span)  # zero error a ring, not the centre
    ax.set_rlim(lo - 0.05 * span, hi + 0.05 * span)
    ring = np.linspace(0.0, 2.0 * math.pi, 361)
    ax.plot(ring, np.zeros_like(ring), color="0.5", linewidth=0.8, linestyle="--")
    ax.plot(theta, error_um, color=style.colour(0), linewidth=0.9)
    ax.set_title(title or "radial error [µm] over the angle", fontsize="medium")
    ax.grid(True, alpha=0.3)
    return fig
