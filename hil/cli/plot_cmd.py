"""``hil plot``: pictures of recordings (errors, zooms, forces, XY path; overlays of several).

matplotlib is imported when the command runs, not when ``hil`` starts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import click

from hil.cli.common import friendly_errors
from kernel.errors import BenchError

if TYPE_CHECKING:
    from hil.plots.series import RecordingSeries

FORMATS = ("png", "svg")
T = TypeVar("T")


def read_each(paths: Sequence[Path], read: Callable[[Path], T]) -> tuple[list[T], int]:
    """``read`` every path; one that fails with a bench error is reported on one line on
    stderr (its traceback with ``--debug``) and left out. Returns what was read and how many
    failed."""
    debug = bool(click.get_current_context().find_root().params.get("debug"))
    done: list[T] = []
    failed = 0
    for path in paths:
        try:
            done.append(read(path))
        except BenchError as err:
            if debug:
                raise
            click.echo(f"Error: {err}", err=True)
            failed += 1
    return done, failed


@click.command("plot")
@click.argument("recordings", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out", "folder", type=click.Path(file_okay=False, path_type=Path),
    default=Path("plots"), show_default=True, help="folder for the pictures",
)  # fmt: skip
@click.option(
    "--format", "fmt", type=click.Choice(FORMATS), default="png", show_default=True,
    help="picture format",
)  # fmt: skip
@friendly_errors
def plot_command(recordings: tuple[Path, ...], folder: Path, fmt: str) -> None:
    """Draw each of RECORDINGS (.mcap, also one cut short) into the folder as STEM.KIND.FMT
    (STEM: the file name without .mcap): KIND error (position and velocity error over time,
    reversals marked), zoom (the error around each reversal / zero-velocity region), forces
    (force terms against the emulated drive's true friction and applied force); a two-axis
    recording per axis (STEM.AXIS.KIND) and xy (path, radial error magnified) and polar
    (radial error over the angle). Several recordings also give overlay.error and
    overlay.zoom, one colour per recording. A file that is no recording of the bench is
    reported on one line and the others are still drawn (exit status 1)."""
    from hil.plots.series import read_series

    series, failed = read_each(recordings, read_series)
    written = _draw(series, folder, fmt) if series else 0  # a bad file alone: no matplotlib
    if written:
        click.echo(f"{written} pictures in {folder}/")
    if failed:
        click.get_current_context().exit(1)  # each named on its line above


def _draw(series: Sequence[RecordingSeries], folder: Path, fmt: str) -> int:
    """Write the pictures of each recording (and the overlays of several); how many."""
    from hil.plots.recording_plots import (
        OVERLAY,
        overlay_figures,
        recording_figures,
        write_figures,
    )
    from hil.plots.series import unique_stems

    written = 0
    for one, stem in zip(series, unique_stems(series, reserved=(OVERLAY,)), strict=True):
        files = write_figures(recording_figures(one, stem), folder, fmt)
        written += len(files)
        click.echo(f"{one.recording.path}: {', '.join(f.name for f in files)}")
    if len(series) > 1:
        files = write_figures(overlay_figures(series), folder, fmt)
        written += len(files)
        click.echo(f"overlay of {len(series)} recordings: {', '.join(f.name for f in files)}")
    return written
