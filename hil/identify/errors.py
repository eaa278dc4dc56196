"""What a fit raises when its data cannot identify the model."""

from __future__ import annotations

from kernel.errors import BenchError


class IdentificationError(BenchError, ValueError):
    """The data cannot identify the model (no motion, one direction only, too few velocities,
    clipped force, ...); the message says which data and what was expected, on one line."""

    def __init__(self, what: str, expected: str) -> None:
        self.what = what
        self.expected = expected
        super().__init__(f"{what}: {expected}")
