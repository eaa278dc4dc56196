"""One look for every picture the bench draws: figure size, colours, display units, saving.

Figures are drawn on matplotlib's Agg canvas (:class:`~matplotlib.figure.Figure` with no
pyplot state, so no window and no global figure list). Inside the bench everything is SI;
pictures show lengths in µm or mm and velocities in mm/s, the unit in every axis label.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Final

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

__all__ = [
    "DPI",
    "FORMATS",
    "MICROMETRES",
    "MILLIMETRES",
    "MM_PER_S",
    "SIZE",
    "colour",
    "encode",
    "figure",
    "grid",
    "save",
]

FORMATS: Final = ("png", "svg")
"""File formats a picture can be written in."""
SIZE: Final = (7.0, 4.5)
"""Default figure size, inches."""
DPI: Final = 100

MICROMETRES: Final = 1e6
"""m -> µm, for errors and presliding displacements."""
MILLIMETRES: Final = 1e3
"""m -> mm, for positions."""
MM_PER_S: Final = 1e3
"""m/s -> mm/s, for velocities."""

_PALETTE: Final = (
    "tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
    "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan",
)  # fmt: skip


def colour(index: int) -> str:
    """The colour of the ``index``-th recording (or curve) of an overlay."""
    return _PALETTE[index % len(_PALETTE)]


def figure(size: tuple[float, float] = SIZE, *, polar: bool = False) -> tuple[Figure, Axes]:
    """A figure with one axes on an Agg canvas (``polar``: polar axes, angle in radians)."""
    fig = Figure(figsize=size, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(projection="polar" if polar else None)


def grid(
    rows: int, cols: int = 1, size: tuple[float, float] | None = None, *, sharex: bool = False
) -> tuple[Figure, NDArray[np.object_]]:
    """A figure with ``rows`` x ``cols`` axes (a 2-D array of :class:`Axes`) on an Agg canvas;
    ``size`` defaults to the default width and 2.6 inches per row."""
    fig = Figure(figsize=size or (SIZE[0], 2.6 * rows), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig, np.asarray(axes, dtype=object)


def save(fig: Figure, path: Path, fmt: str = "png") -> Path:
    """Write ``fig`` to ``path`` (folders made as needed) in ``fmt`` (one of
    :data:`FORMATS`), laid out tightly; returns ``path``."""
    data = encode(fig, fmt)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def encode(fig: Figure, fmt: str = "png") -> bytes:
    """The bytes of ``fig`` as a file in ``fmt`` (one of :data:`FORMATS`), laid out tightly
    (what :func:`save` writes; e.g. for a page that embeds the picture); a figure with a
    layout engine of its own (e.g. tight within a ``rect``) is laid out by it."""
    if fmt not in FORMATS:
        raise ValueError(f"picture format {fmt!r}: expected one of {', '.join(FORMATS)}")
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=DPI)
    return buffer.getvalue()
