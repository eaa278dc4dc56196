"""The one drive-link interface the controller talks to, whatever the protocol behind it.

A link is driven by a cyclic master (:mod:`hil.link.cyclic`): the master produces the cycle
(SYNC), collects every link's feedback for it, asks the controller for commands and hands them
back to the links. Backends implement the abstract methods; the checks that every backend needs
(force limit, state) live here once. The controller's side of a link is SI at the nut: it takes
and gives force [N], position [m] and velocity [m/s]; the drive's units (counts, per mille of the
rated torque) exist only behind it, converted in :class:`protocols.units.DriveScaling`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass


@dataclass(frozen=True)
class Feedback:
    """One cycle's feedback from a drive, SI, linear equivalents at the nut.

    position [m] (motor encoder, position actual 0x6064); velocity [m/s] (velocity actual
    0x606C); force [N] (torque actual 0x6077, NaN when the PDOs do not carry it); statusword
    0x6041; fresh: False when this cycle's feedback frames did not arrive and the values are
    the last ones known.
    """

    position: float
    velocity: float
    force: float
    statusword: int
    fresh: bool


@dataclass(frozen=True)
class DriveInfo:
    """What a link learns from the drive when it connects.

    counts_per_rev [counts/rev]; rated_torque [N m]; max_torque [N m] (0x6072); lead [m/rev];
    vendor_id, product_code, revision (0x1018); name (0x1008).
    """

    node_id: int
    name: str
    vendor_id: int
    product_code: int
    revision: int
    counts_per_rev: int
    rated_torque: float
    max_torque: float
    lead: float


class DriveLink(ABC):
    """A drive the controller commands in force at the nut, one cycle at a time (the drive
    itself runs in torque)."""

    node_id: int

    @abstractmethod
    def connect(self) -> DriveInfo:
        """Reach the drive, check it is what we expect, learn its scaling."""

    @abstractmethod
    def configure(
        self, cycle_period: float, position_limits: tuple[float, float] | None = None
    ) -> None:
        """Set up cyclic exchange (PDO mapping, cycle period [s], watchdog) and the position
        limits [m] while not enabled."""

    @abstractmethod
    def enable(self) -> None:
        """Bring the drive to torque control (CiA 402: OPERATION ENABLED in CST)."""

    @abstractmethod
    def begin_cycle(self) -> None:
        """A new cycle started (SYNC sent): feedback that arrives now belongs to it."""

    @abstractmethod
    def has_feedback(self) -> bool:
        """True once this cycle's feedback frames all arrived."""

    @abstractmethod
    def feedback(self) -> Feedback:
        """This cycle's feedback (the last known, flagged not fresh, if it did not arrive)."""

    @abstractmethod
    def _send_force(self, force: float) -> None:
        """Send a force command [N] that is already within the limit."""

    @abstractmethod
    def quick_stop(self) -> None:
        """Stop now: torque off through the drive's quick-stop reaction."""

    @abstractmethod
    def disable(self) -> None:
        """Remove torque and leave torque control (CiA 402: shutdown)."""

    @abstractmethod
    def fault(self) -> str | None:
        """Why the drive cannot be commanded any more (faulted, EMCY), or None."""

    def fault_codes(self) -> tuple[int, ...]:
        """The EMCY error codes of the drive's fault (empty while it is not faulted, or when
        it sent none)."""
        return ()

    @property
    @abstractmethod
    def force_limit(self) -> float:
        """Largest force magnitude [N] this link will command."""

    def send_force(self, force: float) -> float:
        """Command a force [N] for the next cycle, clipped to the limit; returns what was
        sent. A non-finite command sends zero (and is what the caller must fix)."""
        if not math.isfinite(force):
            force = 0.0
        limit = self.force_limit
        clipped = min(max(force, -limit), limit)
        self._send_force(clipped)
        return clipped
