"""``hil analyze``: the metrics of a recording, also of one cut short."""

from __future__ import annotations

import json
from pathlib import Path

import click

from hil.analysis.report import analyze, format_report
from hil.cli.common import friendly_errors
from hil.cli.progress import read_with_progress


@click.command("analyze")
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="print the metrics as JSON")
@click.option("--bitrate", type=click.IntRange(min=1), default=1_000_000, show_default=True)
@friendly_errors
def analyze_command(recording: Path, as_json: bool, bitrate: int) -> None:
    """Peak and RMS position error, peak velocity error, errors around velocity reversals,
    cycles, missed deadlines and jitter, bus load."""
    report = analyze(read_with_progress(recording), bitrate=bitrate)
    if as_json:
        click.echo(json.dumps(report.as_dict(), indent=2, sort_keys=True))
    else:
        click.echo(format_report(report))
