"""The pictures of recordings (``hil plot``, ``hil report``): per recording and kind, and the
overlays of several.

Names (``DIR/NAME.FMT``, FMT ``png`` or ``svg``), with STEM the recording's file name without
``.mcap``:

* ``STEM.error``: position and velocity error over time, reversals dashed, zero-velocity
  regions shaded;
* ``STEM.zoom``: the position error around each reversal / zero-velocity region (none if the
  trial has neither);
* ``STEM.forces``: the force terms against the plant's true applied force and friction;
* two-axis recordings: those per axis as ``STEM.AXIS.error`` ..., and ``STEM.xy`` (the XY
  path, radial error magnified) and ``STEM.polar`` (radial error over the angle) around the
  circle fitted to the reference path (none if it is no circle);
* several recordings: ``overlay.error`` and ``overlay.zoom``, one colour per recording (each
  axis of a two-axis one), the legend naming trial and compensation.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

from matplotlib.figure import Figure

from hil.analysis.compare import resolved_trial
from hil.plots import style
from hil.plots.contour import fit_circle, polar_error_figure, xy_path_figure
from hil.plots.errors import Run, error_figure, zoom_figure
from hil.plots.forces import force_figure
from hil.plots.series import AxisSeries, RecordingSeries
from kernel.errors import ConfigError

__all__ = ["OVERLAY", "overlay_figures", "recording_figures", "write_figures"]

OVERLAY = "overlay"
"""Stem of the overlay pictures."""

Named = tuple[str, Figure]
"""A picture and its name without the format (``STEM.KIND``)."""


def _title(series: RecordingSeries, axis: AxisSeries, what: str) -> str:
    where = f" ({axis.name})" if len(series.axes) > 1 else ""
    cut = " [truncated]" if series.recording.truncated else ""
    return f"{series.label}{where}{cut}: {what}"


def recording_figures(series: RecordingSeries, stem: str | None = None) -> Iterator[Named]:
    """The pictures of one recording, named ``STEM.KIND`` (see the module docstring); each is
    made when it is asked for, so a caller can write and close it before the next."""
    stem = series.stem if stem is None else stem
    several = len(series.axes) > 1
    feedforward = str(resolved_trial(series.recording).get("feedforward_kind", "inertia"))
    for axis in series.axes:
        prefix = f"{stem}.{axis.name}" if several else stem
        run: Run = (series.label, axis)
        yield f"{prefix}.error", error_figure([run], _title(series, axis, "tracking errors"))
        zoom = zoom_figure([run], _title(series, axis, "zoom on reversals / zero velocity"))
        if zoom is not None:
            yield f"{prefix}.zoom", zoom
        forces = force_figure(axis, _title(series, axis, "force terms"), feedforward=feedforward)
        yield f"{prefix}.forces", forces
    if len(series.axes) == 2:
        yield from _contour(series, stem)


def _contour(series: RecordingSeries, stem: str) -> Iterator[Named]:
    x_axis, y_axis = series.axes
    n = min(len(x_axis.cycles), len(y_axis.cycles))  # a file cut short may end between them
    x, y = x_axis.cycles["position"][:n], y_axis.cycles["position"][:n]
    x_ref, y_ref = x_axis.cycles["ref_position"][:n], y_axis.cycles["ref_position"][:n]
    try:
        circle = fit_circle(x_ref, y_ref)
    except ConfigError:
        return  # the reference is no circle: no circular-test pictures
    where = f"{x_axis.name}{y_axis.name}"
    yield (
        f"{stem}.xy",
        xy_path_figure(
            x,
            y,
            x_ref,
            y_ref,
            circle,
            title=f"{series.label}: {where} path",
        ),
    )
    yield (
        f"{stem}.polar",
        polar_error_figure(x, y, circle, title=f"{series.label}: radial error [µm] over the angle"),
    )


def overlay_figures(many: Sequence[RecordingSeries]) -> Iterator[Named]:
    """``overlay.error`` and ``overlay.zoom`` (around the first recording's windows) of
    several recordings, one colour per recording axis."""
    runs: list[Run] = [
        (s.label + (f" ({a.name})" if len(s.axes) > 1 else ""), a) for s in many for a in s.axes
    ]
    yield f"{OVERLAY}.error", error_figure(runs, "tracking errors of the recordings")
    zoom = zoom_figure(runs, "position error at the first recording's reversals")
    if zoom is not None:
        yield f"{OVERLAY}.zoom", zoom


def write_figures(named: Iterator[Named], folder: Path, fmt: str) -> list[Path]:
    """Write each picture to ``folder/NAME.FMT`` (overwriting a picture of that name) and
    return the files."""
    files = []
    for name, fig in named:
        files.append(style.save(fig, folder / f"{name}.{fmt}", fmt))
        fig.clear()
    return files
