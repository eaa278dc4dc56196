"""``hil export``: a recording's frames as a python-can log, or its topics as CSV/Parquet."""

from __future__ import annotations

from pathlib import Path

import click

from hil.cli.common import friendly_errors
from hil.export.export import FORMATS, export_recording


@click.command("export")
@click.argument("recording", type=click.Path(path_type=Path))
@click.option(
    "--format", "fmt", type=click.Choice(FORMATS), required=True,
    help="asc, blf, mf4: the CAN frames as a python-can log (one file); csv, parquet: a "
    "directory with one table per topic (frames, cycle, truth, pdo; SI units in the column "
    "names; frames.csv in python-can's CSV)",
)  # fmt: skip
@click.option(
    "--out", "output", type=click.Path(path_type=Path), default=None,
    help="file (CAN logs) or directory (tables); default beside the recording",
)  # fmt: skip
@click.option("--force", is_flag=True, help="replace existing output files")
@friendly_errors
def export_command(recording: Path, fmt: str, output: Path | None, force: bool) -> None:
    """Export RECORDING (MCAP) for CANalyzer, PCAN-View, SavvyCAN, can.LogReader or pandas."""
    for path in export_recording(recording, fmt, output, force=force):
        click.echo(f"wrote {path}")
