"""``hil report``: one self-contained HTML page of recordings, folders of them, or a
``hil reproduce`` folder.

matplotlib (and, for a folder, the document matrices) are imported when the command runs.
"""

from __future__ import annotations

import os
from pathlib import Path

import click

from hil.cli.common import friendly_errors
from hil.cli.plot_cmd import read_each
from hil.recording.errors import RecordingNotFoundError
from kernel.errors import ConfigError

PAGE_SUFFIXES = (".html", ".htm")
"""What ``--out`` may end with: a page is never written over a recording or an export."""


def _inputs(paths: tuple[Path, ...]) -> list[tuple[Path | None, list[Path]]]:
    """(folder, its recordings) per folder given, and (None, the files given) for the files;
    a folder's recordings are its ``*.mcap`` files, in name order."""
    groups: list[tuple[Path | None, list[Path]]] = []
    files: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = sorted(path.glob("*.mcap"))
            if not found:
                raise ConfigError(str(path), "recordings", "a folder holding .mcap recordings")
            groups.append((path, found))
        elif not path.exists():
            raise RecordingNotFoundError(path, "no such file or folder; expected a recording")
        else:
            files.append(path)
    return ([(None, files)] if files else []) + groups


@click.command("report")
@click.argument("sources", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out", "output", type=click.Path(dir_okay=False, path_type=Path),
    default=Path("report.html"), show_default=True, help="the HTML page to write",
)  # fmt: skip
@click.option("--title", default="friction-hil-bench report", show_default=True)
@friendly_errors
def report_command(sources: tuple[Path, ...], output: Path, title: str) -> None:
    """Write one self-contained HTML page (pictures embedded, no script, nothing fetched) of
    SOURCES: recordings (.mcap) and folders of them. Per recording: the trial settings, the
    metrics (µm, mm/s) and the pictures of `hil plot`; per folder (and for the files given
    together) the comparison table and the overlays; a `hil reproduce` folder also its table
    beside the document's and the document's statements, holds or FAILS. A file that is no
    recording of the bench is reported on one line and left out (exit status 1)."""
    if output.suffix.lower() not in PAGE_SUFFIXES:  # never a recording's or an export's name
        raise ConfigError(
            "--out", str(output), "a name ending in .html (a page is never written over a "
            "recording or an export)",
        )  # fmt: skip
    inputs = _inputs(sources)  # a missing source is named before anything heavy is loaded
    from hil.plots.series import RecordingSeries, read_series

    read: list[tuple[Path | None, list[RecordingSeries]]] = []
    failed = 0
    for folder, files in inputs:
        series, bad = read_each(files, read_series)
        failed += bad
        if series:
            read.append((folder, series))
    if read:  # matplotlib only when there is something to draw
        from hil.report.page import Group, report_page
        from hil.report.reproduce import reproduction

        groups = [
            Group(
                "recordings" if folder is None else str(folder),
                tuple(series),
                None if folder is None else reproduction(series),
            )
            for folder, series in read
        ]
        page = report_page(groups, title)
        output.parent.mkdir(parents=True, exist_ok=True)
        partial = output.with_name(output.name + ".partial")
        partial.write_text(page, encoding="utf-8")
        os.replace(partial, output)  # a reader never sees half a page
        count = sum(len(g.series) for g in groups)
        click.echo(f"wrote {output} ({count} recordings, {len(page) / 1e6:.1f} MB)")
    if failed:
        click.get_current_context().exit(1)  # each named on its line above
