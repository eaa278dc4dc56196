"""Tracking errors of a trial: position and velocity error over time with the reversals marked,
and a zoom on each reversal / zero-velocity region (one small axes each).

Each run is a (label, axis) pair; several runs overlay in :func:`hil.plots.style.colour` order
with a legend naming them. Errors are shown in µm and mm/s, times in s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from hil.analysis.metrics import ZeroVelocityRegion
from hil.plots import style
from hil.plots.series import AxisSeries

__all__ = ["MAX_ZOOMS", "Run", "Window", "error_figure", "zoom_figure", "zoom_windows"]

MAX_ZOOMS: Final = 16
"""Most windows a zoom figure shows (the first ones in time; the title says how many)."""

Run = tuple[str, AxisSeries]
"""A curve set to draw: its legend label and the axis it comes from."""


@dataclass(frozen=True)
class Window:
    """A stretch of the trial worth a zoom: the window around one or more reversals and
    zero-velocity regions that overlap.

    :param start_s: start, s.
    :param end_s: end, s.
    :param title: what is in it, e.g. ``reversal 6.00 s (-), P2N``.
    """

    start_s: float
    end_s: float
    title: str


def zoom_windows(axis: AxisSeries) -> list[Window]:
    """The windows of ``axis``' reversals and zero-velocity regions (their ±0.1 s windows),
    overlapping ones merged, in time order."""
    pieces = [
        (
            r.window_start_s,
            r.window_end_s,
            f"reversal {r.t_s:.2f} s ({'+' if r.direction > 0 else '-'})",
        )
        for r in axis.reversals
    ] + [(z.window_start_s, z.window_end_s, _region_title(z)) for z in axis.regions]
    pieces.sort(key=lambda piece: piece[0])  # stable: a reversal before its region
    merged: list[tuple[float, float, list[str]]] = []
    for start, end, what in pieces:
        if merged and start <= merged[-1][1]:
            last = merged[-1]
            merged[-1] = (last[0], max(last[1], end), [*last[2], what])
        else:
            merged.append((start, end, [what]))
    return [Window(s, e, ", ".join(titles)) for s, e, titles in merged]


def _region_title(region: ZeroVelocityRegion) -> str:
    if region.end_s - region.start_s < 5e-3:
        return f"{region.pattern} at {region.start_s:.2f} s"
    return f"{region.pattern} {region.start_s:.2f}-{region.end_s:.2f} s"


def _mark_events(ax: Axes, axis: AxisSeries, start: float = -np.inf, end: float = np.inf) -> None:
    """Reversals as dashed lines, zero-velocity regions shaded (those within start..end)."""
    for r in axis.reversals:
        if start <= r.t_s <= end:
            ax.axvline(r.t_s, color="0.35", linestyle="--", linewidth=0.8)
    for z in axis.regions:
        if z.end_s >= start and z.start_s <= end:
            end_s = max(z.end_s, z.start_s + 1e-4)  # a one-cycle region still shows
            ax.axvspan(z.start_s, end_s, color="tab:gray", alpha=0.18, linewidth=0)


def error_figure(runs: Sequence[Run], title: str = "") -> Figure:
    """Position error [µm] and velocity error [mm/s] over time, one colour per run; the first
    run's reversals dashed, its zero-velocity regions shaded."""
    several = len(runs) > 1
    fig, axes = style.grid(2, 1, size=(9.5, 5.2) if several else None, sharex=True)
    position, velocity = axes[0, 0], axes[1, 0]
    alpha = 0.7 if several else 1.0  # an overlay's later runs do not hide the first
    for index, (label, axis) in enumerate(runs):
        c = axis.cycles
        line = {"color": style.colour(index), "linewidth": 0.8, "alpha": alpha}
        position.plot(c["t"], c["error"] * style.MICROMETRES, label=label, **line)
        velocity.plot(c["t"], c["velocity_error"] * style.MM_PER_S, **line)
    if runs:
        for ax in (position, velocity):
            _mark_events(ax, runs[0][1])
    position.set_ylabel("position error [µm]")
    velocity.set_ylabel("velocity error [mm/s]")
    velocity.set_xlabel("time [s]")
    for ax in (position, velocity):
        ax.grid(True, alpha=0.3)
    if several:
        position.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    position.set_title(title or "tracking errors (dashed: reversals, shaded: zero velocity)")
    return fig


def zoom_figure(runs: Sequence[Run], title: str = "") -> Figure | None:
    """Position error [µm] around each window of the first run (:func:`zoom_windows`), every
    run in it; None when the first run has no reversal and no zero-velocity region."""
    if not runs:
        return None
    windows = zoom_windows(runs[0][1])
    if not windows:
        return None
    shown = windows[:MAX_ZOOMS]
    several = len(runs) > 1
    cols = min(len(shown), 4)
    rows = -(-len(shown) // cols)
    legend_in = 0.1 + 0.2 * len(runs) if several else 0.0  # [in] the legend beneath
    size = (max(style.SIZE[0], 2.6 * cols), 2.4 * rows + legend_in)
    fig, axes = style.grid(rows, cols, size=size)
    for k, window in enumerate(shown):
        ax = axes[k // cols, k % cols]
        for index, (label, axis) in enumerate(runs):
            c = axis.cycles
            t = c["t"]
            inside = (t >= window.start_s) & (t <= window.end_s)
            ax.plot(t[inside], c["error"][inside] * style.MICROMETRES, color=style.colour(index),
                    linewidth=0.9, label=label)  # fmt: skip
        _mark_events(ax, runs[0][1], window.start_s, window.end_s)
        ax.set_title(window.title, fontsize="small")
        ax.tick_params(labelsize="x-small")
        ax.grid(True, alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel("error [µm]", fontsize="small")
        if k // cols == rows - 1 or k + cols >= len(shown):
            ax.set_xlabel("time [s]", fontsize="small")
    for k in range(len(shown), rows * cols):
        axes[k // cols, k % cols].set_axis_off()
    more = f" ({len(shown)} of {len(windows)} windows)" if len(windows) > len(shown) else ""
    fig.suptitle((title or "position error at the reversals and zero-velocity regions") + more)
    if several:  # beneath the windows, not in a cell of its own (no empty row of axes)
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", fontsize="small", frameon=False)
        fig.set_layout_engine("tight", rect=(0.0, legend_in / size[1], 1.0, 1.0))
    return fig
