"""The drive link of the direct engine: a drive in this process (the emulator's
:class:`~drive_emulator.direct_drive.DirectDrive`, an :class:`InProcessDrive`), no bus.

It is the master's side of :class:`~hil.link.cia402.CiA402Link` without the frames: the same
scaling read from the same objects (:meth:`protocols.units.DriveScaling.from_objects`), the
same force limit from 0x6072, the force rounded to per mille exactly as the RPDO carries it
and the feedback decoded with the same factors (:meth:`~protocols.units.DriveScaling.
feedback_factors`). A command takes effect at the next :meth:`DirectLink.sync`, as an RPDO of
transmission type 1 does at the next SYNC; every cycle's feedback is fresh.
"""

from __future__ import annotations

import math
from typing import Protocol

from hil.link.base import DriveInfo, DriveLink, Feedback
from hil.link.pdo_plan import STANDARD, TORQUE_ACTUAL, PdoPlan
from kernel.errors import LinkError
from protocols import units
from protocols.cia402 import OperationMode, PowerState
from protocols.od import Index
from protocols.units import DriveScaling


class InProcessDrive(Protocol):
    """A CiA 402 drive stepped by calls: local object access, enable/disable, one SYNC with
    a target torque [per mille], its feedback in drive units."""

    node_id: int

    @property
    def fault_code(self) -> int | None: ...

    @property
    def power_state(self) -> PowerState: ...

    @property
    def statusword(self) -> int: ...

    def value(self, index: int, subindex: int = 0) -> int: ...

    def write(self, index: int, subindex: int, value: int) -> None: ...

    def enable(self) -> None: ...

    def quick_stop(self) -> None: ...

    def disable(self) -> None: ...

    def sync(self, target: int) -> None: ...

    def feedback(self) -> tuple[int, int, int]: ...


class DirectLink(DriveLink):
    """Master side of one in-process drive; ``plan`` decides only whether the feedback carries
    the torque actual value (NaN otherwise, as over CAN)."""

    def __init__(
        self, drive: InProcessDrive, *, plan: PdoPlan = STANDARD, force_limit: float | None = None
    ) -> None:
        self.drive = drive
        self.node_id = drive.node_id
        self._with_torque = plan.carries(TORQUE_ACTUAL)
        self._limit_request = force_limit
        self._limit = 0.0
        self._scaling: DriveScaling | None = None
        self._factors = (0.0, 0.0, 0.0)
        self._target = 0  # per mille, in force from the next sync
        self._feedback = Feedback(0.0, 0.0, math.nan, 0, False)

    def connect(self) -> DriveInfo:
        """Read the scaling, the max torque and the identity from the drive's objects."""
        drive = self.drive
        increments = drive.value(Index.POSITION_ENCODER_RESOLUTION, 1)
        lead = units.micrometres_to_lead(
            drive.value(Index.FEED_CONSTANT, 1), drive.value(Index.FEED_CONSTANT, 2)
        )
        scaling = DriveScaling.from_objects(increments, drive.value(Index.MOTOR_RATED_TORQUE), lead)
        max_permille = drive.value(Index.MAX_TORQUE)
        max_force = scaling.permille_to_max_force(max_permille)
        request = self._limit_request
        self._limit = max_force if request is None else min(request, max_force)
        self._scaling = scaling
        self._factors = scaling.feedback_factors()
        identity = [drive.value(Index.IDENTITY, sub) for sub in (1, 2, 3)]
        return DriveInfo(
            node_id=self.node_id,
            name="direct",
            vendor_id=identity[0],
            product_code=identity[1],
            revision=identity[2],
            counts_per_rev=increments,
            rated_torque=scaling.rated_torque,
            max_torque=scaling.permille_to_max_torque(max_permille),
            lead=lead,
        )

    def configure(
        self, cycle_period: float, position_limits: tuple[float, float] | None = None
    ) -> None:
        """Cycle period 0x1006, software position limits 0x607D, mode 10."""
        scaling = self._require_connected()
        if position_limits is not None:
            low, high = position_limits
            if not low < high:
                raise LinkError(f"node {self.node_id}: position limits {low} >= {high} m")
            self.drive.write(Index.SOFTWARE_POSITION_LIMIT, 1, scaling.position_to_counts(low))
            self.drive.write(Index.SOFTWARE_POSITION_LIMIT, 2, scaling.position_to_counts(high))
        period = units.seconds_to_microseconds(cycle_period)
        self.drive.write(Index.COMMUNICATION_CYCLE_PERIOD, 0, period)
        self.drive.write(Index.MODES_OF_OPERATION, 0, int(OperationMode.CYCLIC_SYNCHRONOUS_TORQUE))

    def enable(self) -> None:
        self._require_connected()
        self.drive.enable()
        if self.drive.power_state is not PowerState.OPERATION_ENABLED:
            raise LinkError(
                f"node {self.node_id}: drive stayed in {self.drive.power_state.name} "
                "instead of OPERATION_ENABLED"
            )

    def sync(self) -> None:
        """One cycle of the drive with the command last sent; its feedback is then this
        cycle's."""
        drive = self.drive
        drive.sync(self._target)
        position, velocity, torque = drive.feedback()
        to_m, to_m_per_s, to_n = self._factors
        self._feedback = Feedback(
            position=position * to_m,
            velocity=velocity * to_m_per_s,
            force=torque * to_n if self._with_torque else math.nan,
            statusword=drive.statusword,
            fresh=True,
        )

    def begin_cycle(self) -> None:
        pass

    def has_feedback(self) -> bool:
        return True

    def feedback(self) -> Feedback:
        return self._feedback

    def _send_force(self, force: float) -> None:
        self._target = self._require_connected().force_to_permille(force, saturate=True)

    def quick_stop(self) -> None:
        """Zero torque and the drive's quick stop: it brakes on the cycles that follow."""
        self._target = 0
        self.drive.quick_stop()

    def disable(self) -> None:
        self._target = 0
        self.drive.disable()

    def fault(self) -> str | None:
        codes = self.fault_codes()
        if not codes:
            return None
        return (
            f"node {self.node_id}: drive faulted (statusword 0x{self.drive.statusword:04X}, "
            f"EMCY 0x{codes[0]:04X})"
        )

    def fault_codes(self) -> tuple[int, ...]:
        code = self.drive.fault_code
        if code is None or self.drive.power_state not in (
            PowerState.FAULT,
            PowerState.FAULT_REACTION_ACTIVE,
        ):
            return ()
        return (code,)

    @property
    def force_limit(self) -> float:
        return self._limit

    def _require_connected(self) -> DriveScaling:
        if self._scaling is None:
            raise LinkError(f"node {self.node_id}: not connected (call connect() first)")
        return self._scaling
