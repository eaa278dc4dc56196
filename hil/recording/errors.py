"""Errors of the recorder and the recording reader.

All derive from :class:`kernel.errors.BenchError` (the bench's one exception root) and from the
matching builtin, so callers can catch either. Messages are one line: the file, then what went
wrong or what was expected.
"""

from __future__ import annotations

from pathlib import Path

from kernel.errors import BenchError

__all__ = [
    "RecordMismatchError",
    "RecorderClosedError",
    "RecordingError",
    "RecordingExistsError",
    "RecordingFormatError",
    "RecordingNotFoundError",
    "RecordingReadError",
    "RecordingWriteError",
]


class RecordingError(BenchError):
    """A recording could not be written or read; ``path`` names the file."""

    def __init__(self, path: Path | str, message: str) -> None:
        self.path = Path(path)
        self.detail = message
        super().__init__(f"{self.path}: {message}")


class RecordingExistsError(RecordingError, FileExistsError):
    """The recording file exists already and ``overwrite`` was not asked for."""


class RecordingNotFoundError(RecordingError, FileNotFoundError):
    """The recording file does not exist."""


class RecordingReadError(RecordingError, OSError):
    """The recording file could not be opened or read (a directory, no permission, I/O)."""


class RecordingFormatError(RecordingError, ValueError):
    """The file is not an MCAP recording of this bench (empty, wrong magic, bad records)."""


class RecordingWriteError(RecordingError, OSError):
    """Writing the recording failed (disk full, I/O error); the file may be incomplete."""


class RecordMismatchError(RecordingError, TypeError):
    """A record does not fit the topic it was given for, or its log time is invalid."""


class RecorderClosedError(RecordingError, RuntimeError):
    """A record was given to a recorder that is closed."""
