"""One exception root for the whole bench.

Every error the bench raises on purpose derives from :class:`BenchError`; the subclasses also
inherit the matching builtin so that callers can catch either (as python-can's
``CanTimeoutError(CanError, TimeoutError)``).
"""

from __future__ import annotations


class BenchError(Exception):
    """Root of every error the bench raises on purpose."""


class ConfigError(BenchError, ValueError):
    """A preset, trial file or option is missing, malformed or out of range.

    The message names the file, the key and what was expected, on one line.
    """

    def __init__(self, source: str, key: str, expected: str) -> None:
        self.source = source
        self.key = key
        self.expected = expected
        super().__init__(f"{source}: '{key}': {expected}")


class ModelError(BenchError, ValueError):
    """A model was asked for something outside its domain (e.g. a Newton solve with no root)."""


class LinkError(BenchError, ConnectionError):
    """The drive link failed: no answer, a protocol error, an SDO abort."""


class LinkTimeoutError(LinkError, TimeoutError):
    """An expected frame did not arrive in time."""
