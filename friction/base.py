"""The one interface every friction model implements.

The same classes serve twice: as ground truth inside the emulated drive (``drive_emulator``) and as
compensators inside the controller. They are pure: no I/O, no clock, no randomness.

Sign convention: a model returns the friction force *opposing* motion, positive for positive
velocity (the force a drive must add to overcome it). The plant applies it with a minus sign; a
compensator adds it to the command.
"""

from __future__ import annotations

from abc import ABC, abstractmethod


class FrictionModel(ABC):
    """A friction law, possibly with internal state (presliding memory).

    ``step`` is the only way time passes: it advances the internal state over ``dt`` seconds
    assuming the velocity is constant over that interval, and returns the friction force at the
    end of the interval. Static (memoryless) models ignore ``dt``.
    """

    @abstractmethod
    def step(self, velocity: float, dt: float) -> float:
        """Advance the state over ``dt`` [s] at constant ``velocity`` [m/s]; return force [N]."""

    @abstractmethod
    def reset(self) -> None:
        """Return to the virgin state (no presliding memory, zero internal forces)."""

    def state(self) -> tuple[float, ...]:
        """The internal state as plain numbers, for recording (empty for memoryless models)."""
        return ()
