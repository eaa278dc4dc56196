"""``hil compare``: one row per recording (controller, compensator, tracking errors)."""

from __future__ import annotations

from pathlib import Path

import click

from hil.analysis.compare import comparison_row, to_csv, to_json, to_markdown, to_text
from hil.cli.common import friendly_errors
from hil.cli.progress import read_with_progress

FORMATS = {"text": to_text, "markdown": to_markdown, "json": to_json, "csv": to_csv}


@click.command("compare")
@click.argument("recordings", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--markdown", "fmt", flag_value="markdown", help="a Markdown table")
@click.option("--json", "fmt", flag_value="json", help="JSON, SI units")
@click.option("--csv", "fmt", flag_value="csv", help="CSV, SI units")
@friendly_errors
def compare_command(recordings: tuple[Path, ...], fmt: str | None) -> None:
    """Compare RECORDINGS (.mcap): trial, controller, compensation, peak and RMS position
    error, peak velocity error, and the errors at the velocity reversals."""
    rows = [comparison_row(read_with_progress(path)) for path in recordings]
    click.echo(FORMATS[fmt or "text"](rows))
