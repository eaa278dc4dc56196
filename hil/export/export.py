"""``hil export``: a recording to one of the formats, without losing a file.

A CAN-log format writes one file (default: the recording's name with the format's suffix); a
table format a directory (default: the recording's name without ``.mcap`` plus ``_csv`` or
``_parquet``; see :mod:`hil.export.tables`). An output that exists is replaced only with
``force``, never the recording itself; each file is written beside its target under a
temporary name and renamed into place when complete (the tables: every one of them written
first, then all renamed), so a failed export leaves what was there.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from hil.export.can_log import CAN_FORMATS, write_can_log
from hil.export.errors import ExportError, ExportExistsError
from hil.export.tables import TABLE_FORMATS, TableFormat, table_files, write_table
from hil.recording.reader import Recording, read_recording

__all__ = ["FORMATS", "LOG_FORMATS", "Exported", "default_output", "export_recording"]

LOG_FORMATS: Final = tuple(f for f in CAN_FORMATS if f not in TABLE_FORMATS)
"""The formats that write one python-can log file (``csv`` writes the tables, its frames in
python-can's CSV)."""
FORMATS: Final = (*LOG_FORMATS, *TABLE_FORMATS)
"""Every format ``hil export`` writes."""


def default_output(recording: Path, fmt: str) -> Path:
    """Where ``fmt`` goes when no output is given: a file beside the recording, or a folder."""
    if fmt in LOG_FORMATS:
        return recording.with_suffix(f".{fmt}")
    return recording.with_name(f"{recording.stem}_{fmt}")


def _check_target(path: Path, recording: Path, force: bool) -> None:
    if path.exists() and path.resolve() == recording.resolve():
        raise ExportError(path, "is the recording itself; choose another output")
    if path.is_dir():
        raise ExportError(path, "is a directory; expected a file to write")
    if path.exists() and not force:
        raise ExportExistsError(path, "exists already")


def _write_atomically(path: Path, write: Callable[[Path], object]) -> None:
    partial = path.with_name(f".{path.name}.partial{path.suffix}")
    try:
        write(partial)
        os.replace(partial, path)
    except OSError as err:
        raise ExportError(path, f"cannot be written ({err.strerror or err})") from err
    finally:
        partial.unlink(missing_ok=True)


@dataclass(frozen=True)
class Exported:
    """What an export wrote, and the reader's word on a recording that was cut short (empty
    for a complete one): what it holds was exported."""

    files: list[Path]
    problem: str = ""


def _write_all_atomically(writes: dict[Path, Callable[[Path], object]]) -> None:
    """Write every file under a temporary name; only when all are written, rename each into
    place (a failure before leaves every target as it was)."""
    partials = {path: path.with_name(f".{path.name}.partial{path.suffix}") for path in writes}
    try:
        for path, write in writes.items():
            try:
                write(partials[path])
            except OSError as err:
                raise ExportError(path, f"cannot be written ({err.strerror or err})") from err
        for path, partial in partials.items():
            os.replace(partial, path)
    finally:
        for partial in partials.values():
            partial.unlink(missing_ok=True)


def export_recording(
    recording: Path, fmt: str, output: Path | None = None, *, force: bool = False
) -> Exported:
    """Export ``recording`` (MCAP) as ``fmt``; returns the files written.

    :raises ExportError: for an output that cannot be written, is the recording or (a CAN log
        format) lacks the format's suffix; ExportExistsError for one that exists without
        ``force``; MissingExtraError for mf4 without asammdf; the reader's errors for the
        recording.
    """
    if fmt not in FORMATS:
        raise ExportError(
            recording, f"unknown format {fmt!r}; expected one of {', '.join(FORMATS)}"
        )
    target = default_output(recording, fmt) if output is None else output
    if fmt in LOG_FORMATS:  # the output checked before the recording is read (it may be long)
        if target.suffix.lower() != f".{fmt}":
            raise ExportError(
                target, f"--format {fmt} writes a file ending in .{fmt} (readers go by suffix)"
            )
        _check_target(target, recording, force)
        data = read_recording(recording)
        _write_atomically(target, lambda p: write_can_log(data.frames, p, fmt))
        return Exported([target], data.problem if data.truncated else "")
    table_format: TableFormat = "csv" if fmt == "csv" else "parquet"
    if target.exists() and not target.is_dir():
        raise ExportError(target, f"is a file; --format {fmt} writes a directory of tables")
    files = table_files(target, table_format)
    for path in files.values():
        _check_target(path, recording, force)
    data = read_recording(recording)
    target.mkdir(parents=True, exist_ok=True)
    _write_all_atomically(
        {
            path: functools.partial(_table, data, topic, table_format)
            for topic, path in files.items()
        }
    )
    return Exported(list(files.values()), data.problem if data.truncated else "")


def _table(recording: Recording, topic: str, fmt: TableFormat, path: Path) -> None:
    write_table(recording, topic, path, fmt)
