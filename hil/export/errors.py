"""The errors of exports and of reading CAN logs; each names the file."""

from __future__ import annotations

from pathlib import Path

from kernel.errors import BenchError

__all__ = ["CanLogError", "ExportError", "ExportExistsError", "MissingExtraError"]


class ExportError(BenchError, OSError):
    """An export cannot be written; the message names the file."""

    def __init__(self, path: Path, what: str) -> None:
        self.path = path
        super().__init__(f"{path}: {what}")


class ExportExistsError(ExportError, FileExistsError):
    """The output exists and replacing it was not asked for (``force``)."""


class CanLogError(BenchError, ValueError):
    """A CAN log cannot be read; the message names the file and what was expected."""

    def __init__(self, path: Path, what: str) -> None:
        self.path = path
        super().__init__(f"{path}: {what}")


class MissingExtraError(BenchError, ImportError):
    """An optional library is not installed; the message names the extra that brings it."""

    def __init__(self, what: str, library: str, extra: str) -> None:
        super().__init__(
            f"{what} needs {library}, which is not installed: "
            f"pip install 'friction-hil-bench[{extra}]'"
        )
