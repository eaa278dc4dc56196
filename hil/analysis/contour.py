"""Contour metrics of a two-axis recording: the radial error of a circle over its angle.

The reference path's centre and radius are its least-squares circle (a circle reference lies
on it to rounding); the measured path is the controller's feedback (``position`` of each
axis' cycles), X the lower node id, Y the other. With theta the reference angle about that
centre (0 deg on +X, 90 deg on +Y):

* radial error dr = |p - c| - R of each cycle; contour RMSE its root mean square;
* quadrant glitch at 0, 90, 180 and 270 deg (X reverses at 0 and 180, Y at 90 and 270): the
  peak |dr| of the cycles whose reference angle lies within ``window_deg`` (default +-5 deg)
  of the reversal; None when the path does not cover the whole window;
* ISO 230-4's figures: circular deviation G, max - min of the measured path's radius about
  its own least-squares centre; radial deviation F, max and min of dr about the nominal
  (reference) centre and radius, and their range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.recording.reader import Recording, Table

__all__ = [
    "DEFAULT_GLITCH_WINDOW_DEG",
    "NODE_COLUMN",
    "QUADRANT_ANGLES_DEG",
    "ContourMetrics",
    "axis_tables",
    "contour_metrics",
    "least_squares_circle",
    "recording_contour",
]

Array = NDArray[np.float64]

NODE_COLUMN = "node_id"
QUADRANT_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)
DEFAULT_GLITCH_WINDOW_DEG = 5.0
"""Half-width of the window around each reversal in which the glitch is the peak |dr|."""


@dataclass(frozen=True)
class ContourMetrics:
    """A circle's contour figures, SI (m); glitches in the order of
    :data:`QUADRANT_ANGLES_DEG`, None where the path does not cover the window."""

    centre: tuple[float, float]
    radius: float
    samples: int
    rmse: float
    peak: float
    glitches: tuple[float | None, ...]
    window_deg: float
    circular_deviation: float
    radial_deviation_max: float
    radial_deviation_min: float

    @property
    def radial_deviation_range(self) -> float:
        """F max - F min [m]."""
        return self.radial_deviation_max - self.radial_deviation_min

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON values, units in the keys."""
        return {
            "centre_m": list(self.centre),
            "radius_m": self.radius,
            "samples": self.samples,
            "contour_rmse_m": self.rmse,
            "contour_peak_m": self.peak,
            "glitch_window_deg": self.window_deg,
            "quadrant_glitch_m": {
                f"{a:g}": g for a, g in zip(QUADRANT_ANGLES_DEG, self.glitches, strict=True)
            },
            "circular_deviation_m": self.circular_deviation,
            "radial_deviation_max_m": self.radial_deviation_max,
            "radial_deviation_min_m": self.radial_deviation_min,
            "radial_deviation_range_m": self.radial_deviation_range,
        }


def least_squares_circle(x: Array, y: Array) -> tuple[float, float, float]:
    """Centre (cx, cy) and radius [m] of the algebraic least-squares circle through the
    points (Kasa's fit: x^2 + y^2 = 2 cx x + 2 cy y + c, solved about the points' mean)."""
    mx, my = float(np.mean(x)), float(np.mean(y))
    u, v = x - mx, y - my
    a = np.column_stack([2.0 * u, 2.0 * v, np.ones_like(u)])
    (cx, cy, c), *_ = np.linalg.lstsq(a, u * u + v * v, rcond=None)
    return mx + float(cx), my + float(cy), math.sqrt(float(c) + cx * cx + cy * cy)


def contour_metrics(
    x_ref: Array, y_ref: Array, x: Array, y: Array, window_deg: float = DEFAULT_GLITCH_WINDOW_DEG
) -> ContourMetrics:
    """The figures of a measured path (x, y) [m] against its reference circle (x_ref, y_ref)."""
    cx, cy, radius = least_squares_circle(x_ref, y_ref)
    dr = np.hypot(x - cx, y - cy) - radius
    theta = np.unwrap(np.arctan2(y_ref - cy, x_ref - cx))
    low, high = float(np.min(theta)), float(np.max(theta))
    half = math.radians(window_deg)
    glitches: list[float | None] = []
    for angle in QUADRANT_ANGLES_DEG:
        peak: float | None = None
        base = math.radians(angle)
        turn = math.floor((low - base) / (2.0 * math.pi))  # every passage of the angle
        while base + 2.0 * math.pi * turn - half <= high:
            centre = base + 2.0 * math.pi * turn
            if low <= centre - half and centre + half <= high:
                inside = np.abs(theta - centre) <= half
                value = float(np.max(np.abs(dr[inside])))
                peak = value if peak is None else max(peak, value)
            turn += 1
        glitches.append(peak)
    mx, my, _ = least_squares_circle(x, y)
    own = np.hypot(x - mx, y - my)
    return ContourMetrics(
        centre=(cx, cy),
        radius=radius,
        samples=len(dr),
        rmse=float(np.sqrt(np.mean(dr * dr))),
        peak=float(np.max(np.abs(dr))),
        glitches=tuple(glitches),
        window_deg=window_deg,
        circular_deviation=float(np.max(own) - np.min(own)),
        radial_deviation_max=float(np.max(dr)),
        radial_deviation_min=float(np.min(dr)),
    )


def axis_tables(cycles: Table, first_node: int = 1) -> dict[int, Table]:
    """The controller cycles of each node id, in node-id order; cycles without a node id (a
    recording made before the column, read as -1) are the trial's node ``first_node``."""
    if NODE_COLUMN not in cycles.columns or not len(cycles):
        return {first_node: cycles}
    nodes = np.where(cycles[NODE_COLUMN] < 0, first_node, cycles[NODE_COLUMN])
    return {
        int(n): Table(cycles.topic, {k: c[nodes == n] for k, c in cycles.columns.items()})
        for n in sorted(set(nodes.tolist()))
    }


def recording_contour(
    recording: Recording, window_deg: float = DEFAULT_GLITCH_WINDOW_DEG
) -> ContourMetrics | None:
    """The contour figures of a recording with exactly two axes that moved in both (X: the
    lower node id), over their common cycles; None for any other recording."""
    axes = list(axis_tables(recording.cycles).values())
    if len(axes) != 2:
        return None
    first, second = axes
    cycles = np.intersect1d(first["cycle"], second["cycle"])
    if len(cycles) < 3:
        return None
    rows = [np.searchsorted(t["cycle"], cycles) for t in (first, second)]
    xr, yr = (t["ref_position"][r] for t, r in zip((first, second), rows, strict=True))
    if np.ptp(xr) == 0.0 or np.ptp(yr) == 0.0:
        return None
    x, y = (t["position"][r] for t, r in zip((first, second), rows, strict=True))
    return contour_metrics(xr, yr, x, y, window_deg)


def format_contour(metrics: ContourMetrics) -> str:
    """A few aligned lines for humans (µm)."""
    um = 1e6
    glitches = ", ".join(
        f"{a:g}° {'-' if g is None else f'{g * um:.3f}'}"
        for a, g in zip(QUADRANT_ANGLES_DEG, metrics.glitches, strict=True)
    )
    rows = [
        ("circle", f"R {metrics.radius * 1e3:.4f} mm about ({metrics.centre[0] * 1e3:.4f}, "
         f"{metrics.centre[1] * 1e3:.4f}) mm, {metrics.samples} cycles"),
        ("contour error", f"RMSE {metrics.rmse * um:.3f} µm, peak {metrics.peak * um:.3f} µm"),
        (f"glitch ±{metrics.window_deg:g}°", f"{glitches} µm"),
        ("circular dev. G", f"{metrics.circular_deviation * um:.3f} µm (ISO 230-4)"),
        ("radial dev. F", f"{metrics.radial_deviation_min * um:.3f} .. "
         f"{metrics.radial_deviation_max * um:.3f} µm, range "
         f"{metrics.radial_deviation_range * um:.3f} µm"),
    ]  # fmt: skip
    return "\n".join(f"{label:<18}{text}" for label, text in rows)
