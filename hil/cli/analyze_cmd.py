"""``hil analyze``: the metrics of a recording, also of one cut short."""

from __future__ import annotations

import json
from pathlib import Path

import click

from hil.analysis.contour import format_contour, recording_contour
from hil.analysis.report import analyze, analyze_axes, format_report
from hil.cli.common import friendly_errors
from hil.cli.progress import read_with_progress


@click.command("analyze")
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print the metrics as JSON")
@click.option("--bitrate", type=click.IntRange(min=1), default=1_000_000, show_default=True)
@friendly_errors
def analyze_command(recording: Path, as_json: bool, bitrate: int) -> None:
    """Peak and RMS position error, peak velocity error, errors around velocity reversals,
    cycles, missed deadlines and jitter, bus load; for a recording of two axes on a circle,
    also each axis' errors and the contour: radial error RMSE, the quadrant glitches (peak
    radial error within ±5° of each reversal), ISO 230-4's circular and radial deviations."""
    read = read_with_progress(recording)
    report = analyze(read, bitrate=bitrate)
    axes = analyze_axes(read, bitrate) if "node_id" in read.cycles.columns else {}
    contour = recording_contour(read)
    if as_json:
        data = report.as_dict()
        if len(axes) > 1:
            data["axes"] = {str(node): a.as_dict() for node, a in axes.items()}
        if contour is not None:
            data["contour"] = contour.as_dict()
        click.echo(json.dumps(data, indent=2, sort_keys=True))
        return
    click.echo(format_report(report))
    if len(axes) > 1:
        for node, axis in axes.items():
            lines = format_report(axis).splitlines()
            picked = [line for line in lines if line.startswith(("position error", "reversals"))]
            click.echo(f"node {node}:\n  " + "\n  ".join(picked))
    if contour is not None:
        click.echo(format_contour(contour))
