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
    if output.suffix.lower() == ".mcap":
        raise ConfigError("--out", str(output), "an .html file, not a recording's name")
    from hil.plots.series import read_series
    from hil.report.page import Group, report_page

    groups: list[Group] = []
    failed = 0
    for folder, files in _inputs(sources):
        series, bad = read_each(files, read_series)
        failed += bad
        if not series:
            continue
        reproduction = None
        if folder is not None:
            from hil.report.reproduce import reproduction as find_reproduction

            reproduction = find_reproduction(series)
        name = str(folder) if folder is not None else "recordings"
        groups.append(Group(name, tuple(series), reproduction))
    if groups:
        page = report_page(groups, title)
        output.parent.mkdir(parents=True, exist_ok=True)
        partial = output.with_name(output.name + ".partial")
        partial.write_text(page, encoding="utf-8")
        os.replace(partial, output)  # a reader never sees half a page
        count = sum(len(g.series) for g in groups)
        click.echo(f"wrote {output} ({count} recordings, {len(page) / 1e6:.1f} MB)")
    if failed:
        click.get_current_context().exit(1)  # each named on its line above
