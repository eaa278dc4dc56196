"""``hil analyze``: the metrics of a recording, also of one cut short, or what a python-can log
of a session tells from its frames alone."""

from __future__ import annotations

import json
from pathlib import Path

import click

from hil.cli.common import friendly_errors
from hil.cli.progress import read_with_progress

_MCAP = ".mcap"


@click.command("analyze")
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print the metrics as JSON")
@click.option("--bitrate", type=click.IntRange(min=1), default=1_000_000, show_default=True)
@click.option(
    "--node-id", type=click.IntRange(1, 127), default=1, show_default=True,
    help="CAN log: the drive whose PDOs to decode",
)  # fmt: skip
@click.option(
    "--pdo", type=click.Choice(["standard", "compact"]), default=None,
    help="CAN log: the PDO plan to decode with (default: the mapping the log's SDO transfers "
    "set up, else standard)",
)  # fmt: skip
@friendly_errors
def analyze_command(
    recording: Path, as_json: bool, bitrate: int, node_id: int, pdo: str | None
) -> None:
    """Peak and RMS position error, peak velocity error, errors around velocity reversals,
    cycles, missed deadlines and jitter, bus load; for a recording of two axes on a circle,
    also each axis' errors and the contour: radial error RMSE, the quadrant glitches (peak
    radial error within ±5° of each reversal), ISO 230-4's circular and radial deviations.
    RECORDING is an MCAP recording, or a python-can log (.asc, .blf, .csv, .mf4, .trc, ...)
    of a session: then bus load, SYNC period and jitter, the drive's reported feedback and
    events, and what frames cannot tell."""
    if recording.suffix.lower() != _MCAP:
        from hil.export.frames_analysis import analyze_can_log, format_frames

        frames = analyze_can_log(recording, node_id=node_id, pdo=pdo, bitrate=bitrate)
        click.echo(json.dumps(frames.as_dict(), indent=2) if as_json else format_frames(frames))
        return
    from hil.analysis.contour import format_contour, recording_contour
    from hil.analysis.report import analyze, analyze_axes, format_report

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
