"""The emulated drive without its communication, for the direct engine.

:class:`DirectDrive` is the drive application of :class:`~drive_emulator.node.DriveNode`, the
same :class:`~drive_emulator.cycle_node.DriveCycle` on the same object store, power state
machine and axis, stepped by calls instead of frames: :meth:`DirectDrive.sync` is what a SYNC
does to a drive whose synchronous RPDO carried ``target`` (the target torque 0x6071, clamped
to +-0x6072 in OPERATION ENABLED with mode 10, the axis advanced by 0x1006, the feedback in
0x6064/0x606C/0x6077, the monitors run). A fault takes the node's transition 13: the error
latched, the fault reaction 0x605E (braking to standstill, or torque off), FAULT at the SYNC
after it ended; :meth:`DirectDrive.disable` lets a reaction under way run to its end, as a
drive does without its master. There is no NMT, SDO, PDO, heartbeat or SYNC watchdog: nothing
of the cycle's numbers depends on them.
"""

from __future__ import annotations

import math

from drive_emulator.axis import EmulatedAxis
from drive_emulator.cycle_node import STANDSTILL_VELOCITY, DriveCycle
from drive_emulator.emcy_node import Fault
from drive_emulator.od_node import ObjectStore
from drive_emulator.state_machine import PowerStateMachine
from drive_emulator.status import statusword
from protocols.cia402 import ControlCommand, PowerState, QuickStopOption, holds_quick_stop
from protocols.datatypes import Value
from protocols.od import Index, load
from protocols.truth import AxisTruth

REACTION_TIME_AT_MOST = 10.0
"""Plant time [s] a fault reaction may take at the end of a run before the torque is removed."""


class DirectDrive:
    """One emulated CiA 402 drive (CST) of node ``node_id`` stepping ``axis``; objects are read
    and written locally (:meth:`value`, :meth:`write`: the EDS's type and range checks, as an
    SDO download has them)."""

    def __init__(
        self, node_id: int, axis: EmulatedAxis, *, standstill_velocity: float = STANDSTILL_VELOCITY
    ) -> None:
        self.node_id = node_id
        self._axis = axis
        self._store = ObjectStore(load(node_id))
        self._power = PowerStateMachine()
        self._cycle = DriveCycle(
            self._store, self._power, axis, standstill_velocity=standstill_velocity
        )
        self._store.reset()
        self._cycle.load_motor_data()
        self._power.initialise()
        self.fault: Fault | None = None
        """The fault that took the drive out of OPERATION ENABLED, None while there is none."""

    @property
    def fault_code(self) -> int | None:
        """The EMCY error code of :attr:`fault` (0x603F), None while there is none."""
        return None if self.fault is None else int(self.fault.code)

    @property
    def power_state(self) -> PowerState:
        """CiA 402 power state."""
        return self._power.state

    @property
    def statusword(self) -> int:
        """Statusword 0x6041 as the drive reports it after the last SYNC."""
        mode = self._store.get_int(Index.MODES_OF_OPERATION_DISPLAY)
        return statusword(self._power, mode, self._cycle.internal_limit)

    def value(self, index: int, subindex: int = 0) -> int:
        """An integer object's current value."""
        return self._store.get_int(index, subindex)

    def write(self, index: int, subindex: int, value: Value) -> None:
        """Write an object with the EDS's checks (SdoAbortError on a refused value); the
        modes of operation 0x6060 is mirrored in 0x6061 as the node does."""
        entry = self._store.entry(index, subindex)
        self._store.check(entry, value)
        if isinstance(value, int):
            self._cycle.check_write(index, subindex, value)
        self._store.write(entry, value, checked=True)
        if index == Index.MODES_OF_OPERATION:
            self._store.put(Index.MODES_OF_OPERATION_DISPLAY, 0, value)

    def enable(self) -> None:
        """Controlwords 0x0006 then 0x000F: OPERATION ENABLED in the mode 0x6060 holds."""
        self._controlwords(ControlCommand.SHUTDOWN, ControlCommand.ENABLE_OPERATION)

    def quick_stop(self) -> None:
        """Controlword 0x0002 (quick stop, from OPERATION ENABLED): the drive brakes along its
        0x605A option's ramp on the cycles that follow (:meth:`sync`), as on the bus."""
        self._controlwords(ControlCommand.QUICK_STOP)

    def disable(self) -> None:
        """Controlword 0x0006 (shutdown): torque off, after 0x0000 (disable voltage) when
        holding in QUICK STOP ACTIVE (its stop done), as the bus master does. A fault reaction
        under way first runs to its end (FAULT), for at most :data:`REACTION_TIME_AT_MOST` of
        cycles of zero target."""
        period = max(self._cycle.period, 1e-6)
        for _ in range(math.ceil(REACTION_TIME_AT_MOST / period)):
            if self._power.state is not PowerState.FAULT_REACTION_ACTIVE:
                break
            self.sync(0)
        if self._power.state is PowerState.FAULT_REACTION_ACTIVE:  # never came to rest
            self._cycle.remove_torque()
            self._power.fault_reaction_complete()
        if holds_quick_stop(self.statusword):  # holding after its stop (5-8): 12 leaves it
            self._controlwords(ControlCommand.DISABLE_VOLTAGE, ControlCommand.SHUTDOWN)
        else:
            self._controlwords(ControlCommand.SHUTDOWN)

    def _controlwords(self, *commands: ControlCommand) -> None:
        """Each of ``commands`` written to 0x6040 in turn, as the node takes a controlword
        (the quick stop option 0x605A in force)."""
        option = QuickStopOption(self._store.get_int(Index.QUICK_STOP_OPTION_CODE))
        for command in commands:
            self._store.put(Index.CONTROLWORD, 0, int(command))
            self._power.controlword(int(command), option)

    def sync(self, target: int) -> None:
        """One SYNC with target torque ``target`` [per mille] in force: command, advance,
        feedback, monitors."""
        if self._cycle.fault_reaction_done:
            self._power.fault_reaction_complete()
        self._store.put(Index.TARGET_TORQUE, 0, target)
        fault = self._cycle.run()
        if fault is not None and self._power.fault():
            self._cycle.begin_fault_reaction(fault)
            self.fault = fault

    def feedback(self) -> tuple[int, int, int]:
        """Position actual 0x6064 [counts], velocity actual 0x606C [counts/s], torque actual
        0x6077 [per mille]."""
        get = self._store.get_int
        return (
            get(Index.POSITION_ACTUAL_VALUE),
            get(Index.VELOCITY_ACTUAL_VALUE),
            get(Index.TORQUE_ACTUAL_VALUE),
        )

    def truth(self) -> AxisTruth:
        """The axis's ground truth at the end of the last cycle."""
        return self._axis.truth()
