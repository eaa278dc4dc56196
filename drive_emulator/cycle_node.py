"""The drive application of one SYNC cycle: torque in, plant step, feedback out, monitors.

:class:`DriveCycle` is the CiA 402 CST "drive" behind the communication: it turns the target
torque 0x6071 into a torque command for the axis (only in OPERATION ENABLED with mode 10,
clamped to +-0x6072), steps the axis by the cycle period 0x1006, writes the feedback into
0x6064/0x606C/0x6077 and runs the monitors (software position limits, quick stop completion,
SYNC loss). A monitor that trips returns a :class:`~drive_emulator.emcy_node.Fault`; carrying
it out (state machine, EMCY) is the node's job. All unit conversions go through
:class:`protocols.units.DriveScaling`.
"""

from __future__ import annotations

import math

from drive_emulator.axis import AxisFeedback, EmulatedAxis
from drive_emulator.emcy_node import Fault, detail_int32, detail_uint16, manufacturer_bytes
from drive_emulator.od_node import ObjectStore
from drive_emulator.state_machine import PowerStateMachine
from protocols import units
from protocols.cia402 import OperationMode, PowerState, QuickStopOption
from protocols.datatypes import DataType
from protocols.error_codes import EmcyCode, ErrorRegister, ManufacturerCode
from protocols.od import Index


class DriveCycle:
    """Steps ``axis`` once per SYNC for the drive whose objects are in ``store``.

    standstill_velocity: |velocity| [rad/s] under which a quick stop counts as complete.
    """

    def __init__(
        self,
        store: ObjectStore,
        power: PowerStateMachine,
        axis: EmulatedAxis,
        *,
        standstill_velocity: float,
    ) -> None:
        self._store = store
        self._power = power
        self._axis = axis
        self._standstill = standstill_velocity
        self.scaling = units.DriveScaling(axis.counts_per_rev, axis.rated_torque)
        self.internal_limit = False  # the last target was clamped to 0x6072 (statusword bit 11)
        self._period_us = -1  # 0x1006 [us] that self._period [s] was converted from
        self._period = 0.0

    @property
    def period(self) -> float:
        """Communication cycle period 0x1006 [s]: the plant step per SYNC."""
        raw = self._store.get_int(Index.COMMUNICATION_CYCLE_PERIOD)
        if raw != self._period_us:
            self._period = units.microseconds_to_seconds(raw)
            self._period_us = raw
        return self._period

    def load_motor_data(self) -> None:
        """Motor objects from the axis: 0x6072 (its peak torque), 0x6076, 0x608F:1, 0x6092:1."""
        peak = self.scaling.max_torque_to_permille(self._axis.max_torque, saturate=True)
        self._store.put(Index.MAX_TORQUE, 0, peak)
        rated = self.scaling.rated_torque_millinewton_metres()
        self._store.put(Index.MOTOR_RATED_TORQUE, 0, rated)
        od = self._store.od
        if (Index.POSITION_ENCODER_RESOLUTION, 1) in od:
            self._store.put(Index.POSITION_ENCODER_RESOLUTION, 1, self._axis.counts_per_rev)
        if (Index.FEED_CONSTANT, 1) in od:  # a drive may not know the screw (no 0x6092)
            self._store.put(Index.FEED_CONSTANT, 1, units.lead_to_micrometres(self._axis.lead))
        self.internal_limit = False

    def run(self) -> Fault | None:
        """One cycle: command, advance, feedback, monitors."""
        self._axis.command_torque(self.torque_command())
        self._axis.advance(self.period)
        return self._feedback(self._axis.feedback())

    def torque_command(self) -> float:
        """Torque [N m] for this cycle; records 0x6074 and the internal-limit flag."""
        demand = 0
        self.internal_limit = False
        mode = self._store.get_int(Index.MODES_OF_OPERATION_DISPLAY)
        if self._power.torque_enabled and mode == OperationMode.CYCLIC_SYNCHRONOUS_TORQUE:
            target = self._store.get_int(Index.TARGET_TORQUE)
            limit = self._store.get_int(Index.MAX_TORQUE)
            demand = max(-limit, min(limit, target))
            self.internal_limit = demand != target
        self._store.put(Index.TORQUE_DEMAND, 0, demand)
        return self.scaling.permille_to_torque(demand)

    def remove_torque(self) -> None:
        """Fault reaction: zero torque at once, no demand, no limit."""
        self._axis.command_torque(0.0)
        self._store.put(Index.TORQUE_DEMAND, 0, 0)
        self.internal_limit = False

    def sync_lost(self, elapsed: float) -> Fault | None:
        """The SYNC-loss monitor, ``elapsed`` [s] after the last SYNC.

        Trips in OPERATION ENABLED once more than (0x2000 + 1/2) cycle periods have passed;
        0x2000 = 0 disables it, and a drive without 0x2000 has no such monitor (it watches its
        master through 0x1016 and 0x1400:5).
        """
        if (Index.SYNC_LOSS_LIMIT, 0) not in self._store.od:
            return None
        limit = self._store.get_int(Index.SYNC_LOSS_LIMIT)
        period = self.period
        if limit == 0 or not self._power.torque_enabled or elapsed <= (limit + 0.5) * period:
            return None
        detail = detail_uint16(int(elapsed / period))
        return Fault(
            EmcyCode.COMMUNICATION,
            ErrorRegister.COMMUNICATION,
            manufacturer_bytes(ManufacturerCode.SYNC_LOSS, detail),
        )

    def _feedback(self, feedback: AxisFeedback) -> Fault | None:
        if not (math.isfinite(feedback.velocity) and math.isfinite(feedback.torque)):
            detail = manufacturer_bytes(ManufacturerCode.FEEDBACK_NOT_FINITE)
            return Fault(EmcyCode.SENSOR, ErrorRegister.MANUFACTURER, detail)
        position = feedback.position_counts
        reported = units.saturate(position, DataType.INTEGER32)
        self._store.put(Index.POSITION_ACTUAL_VALUE, 0, reported)
        velocity = self.scaling.angular_velocity_to_counts(feedback.velocity, saturate=True)
        self._store.put(Index.VELOCITY_ACTUAL_VALUE, 0, velocity)
        torque = self.scaling.torque_to_permille(feedback.torque, saturate=True)
        self._store.put(Index.TORQUE_ACTUAL_VALUE, 0, torque)
        if self._power.state is PowerState.QUICK_STOP_ACTIVE:
            if abs(feedback.velocity) <= self._standstill:
                option = QuickStopOption(self._store.get_int(Index.QUICK_STOP_OPTION_CODE))
                self._power.quick_stop_complete(option)
            return None
        if self._power.torque_enabled:
            return self._position_limits(position, feedback.velocity)
        return None

    def _position_limits(self, position: int, velocity: float) -> Fault | None:
        """Beyond 0x607D and moving further out trips (moving back in is allowed)."""
        low = self._store.get_int(Index.SOFTWARE_POSITION_LIMIT, 1)
        high = self._store.get_int(Index.SOFTWARE_POSITION_LIMIT, 2)
        if position > high and velocity > 0.0:
            which = ManufacturerCode.POSITION_ABOVE_MAX
        elif position < low and velocity < 0.0:
            which = ManufacturerCode.POSITION_BELOW_MIN
        else:
            return None
        detail = manufacturer_bytes(which, detail_int32(position))
        return Fault(EmcyCode.REFERENCE_LIMIT, ErrorRegister.DEVICE_PROFILE, detail)
