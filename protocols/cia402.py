"""CiA 402 (IEC 61800-7-201) drive-profile constants: power states, controlword, statusword, modes.

Values are exactly those of the profile. The state of the power state machine is coded in the
statusword bits 0-3, 5 and 6; :class:`PowerState` holds, for each state, the bits under its mask
(0x004F for the states where bit 5 is free, 0x006F for the others).
"""

from __future__ import annotations

from enum import IntEnum, IntFlag

from protocols.errors import DecodeError

STATE_MASK_4F = 0x004F
"""Mask of the statusword bits that code NOT READY, SWITCH ON DISABLED, FAULT REACTION and FAULT."""
STATE_MASK_6F = 0x006F
"""Mask of the statusword bits that code READY TO SWITCH ON ... QUICK STOP ACTIVE."""


class PowerState(IntEnum):
    """A state of the CiA 402 power state machine; the value is its statusword code."""

    NOT_READY_TO_SWITCH_ON = 0x0000
    SWITCH_ON_DISABLED = 0x0040
    READY_TO_SWITCH_ON = 0x0021
    SWITCHED_ON = 0x0023
    OPERATION_ENABLED = 0x0027
    QUICK_STOP_ACTIVE = 0x0007
    FAULT_REACTION_ACTIVE = 0x000F
    FAULT = 0x0008

    @property
    def mask(self) -> int:
        """The statusword mask under which this state's code is compared."""
        return STATE_MASK_4F if self in _MASK_4F_STATES else STATE_MASK_6F

    @classmethod
    def from_statusword(cls, statusword: int) -> PowerState:
        """Decode the power state from a statusword; raise DecodeError if no state matches."""
        for state in cls:
            if statusword & state.mask == state.value:
                return state
        raise DecodeError(f"statusword 0x{statusword:04X} codes no CiA 402 power state")


_MASK_4F_STATES = frozenset(
    {
        PowerState.NOT_READY_TO_SWITCH_ON,
        PowerState.SWITCH_ON_DISABLED,
        PowerState.FAULT_REACTION_ACTIVE,
        PowerState.FAULT,
    }
)


class Statusword(IntFlag):
    """Bits of the statusword 0x6041."""

    READY_TO_SWITCH_ON = 1 << 0
    SWITCHED_ON = 1 << 1
    OPERATION_ENABLED = 1 << 2
    FAULT = 1 << 3
    VOLTAGE_ENABLED = 1 << 4  # high voltage (DC link) present
    QUICK_STOP = 1 << 5  # active low: 0 while a quick stop is executed
    SWITCH_ON_DISABLED = 1 << 6
    WARNING = 1 << 7
    MANUFACTURER_8 = 1 << 8
    REMOTE = 1 << 9  # the controlword is processed
    TARGET_REACHED = 1 << 10
    INTERNAL_LIMIT_ACTIVE = 1 << 11
    OPERATION_MODE_12 = 1 << 12  # CST: 1 = target torque is used as input to the torque loop
    OPERATION_MODE_13 = 1 << 13
    MANUFACTURER_14 = 1 << 14
    MANUFACTURER_15 = 1 << 15


TARGET_TORQUE_USED = Statusword.OPERATION_MODE_12
"""Statusword bit 12 in cyclic synchronous torque mode (0 = target torque ignored)."""


class Controlword(IntFlag):
    """Bits of the controlword 0x6040."""

    SWITCH_ON = 1 << 0
    ENABLE_VOLTAGE = 1 << 1
    QUICK_STOP = 1 << 2  # active low: 0 commands a quick stop
    ENABLE_OPERATION = 1 << 3
    OPERATION_MODE_4 = 1 << 4
    OPERATION_MODE_5 = 1 << 5
    OPERATION_MODE_6 = 1 << 6
    FAULT_RESET = 1 << 7  # acts on its 0 -> 1 edge
    HALT = 1 << 8
    OPERATION_MODE_9 = 1 << 9


class ControlCommand(IntEnum):
    """The device-control commands of CiA 402, valued as the controlword a master sends for them.

    ``DISABLE_OPERATION`` is coded like ``SWITCH_ON`` (0x0007) and is an alias of it;
    ``ENABLE_OPERATION`` (0x000F) is also "switch on + enable operation" from READY TO SWITCH ON.
    """

    DISABLE_VOLTAGE = 0x0000
    QUICK_STOP = 0x0002
    SHUTDOWN = 0x0006
    SWITCH_ON = 0x0007
    DISABLE_OPERATION = 0x0007
    ENABLE_OPERATION = 0x000F
    FAULT_RESET = 0x0080


def holds_quick_stop(statusword: int) -> bool:
    """True when ``statusword`` is QUICK STOP ACTIVE with its stop done (bit 10, target
    reached: a drive of quick stop option 5-8 holding at rest)."""
    state = PowerState.QUICK_STOP_ACTIVE
    return statusword & (state.mask | Statusword.TARGET_REACHED) == (
        state | Statusword.TARGET_REACHED
    )


def decode_command(controlword: int) -> ControlCommand | None:
    """The level command coded in ``controlword`` (bit 7 clear), or None when bit 7 is set.

    Fault reset is an edge (bit 7 going 0 -> 1); detecting it needs the previous controlword and
    is the state machine's job. Masks per CiA 402: shutdown ``0xxx x110``, switch on
    ``0xxx 0111``, enable operation ``0xxx 1111``, disable voltage ``0xxx xx0x``, quick stop
    ``0xxx x01x``.
    """
    if controlword & Controlword.FAULT_RESET:
        return None
    if controlword & 0x0002 == 0:
        return ControlCommand.DISABLE_VOLTAGE
    if controlword & 0x0006 == 0x0002:
        return ControlCommand.QUICK_STOP
    if controlword & 0x0007 == 0x0006:
        return ControlCommand.SHUTDOWN
    if controlword & 0x000F == 0x0007:
        return ControlCommand.SWITCH_ON
    return ControlCommand.ENABLE_OPERATION


class OperationMode(IntEnum):
    """Values of modes of operation 0x6060 and its display 0x6061."""

    NO_MODE = 0
    PROFILE_POSITION = 1
    VELOCITY = 2
    PROFILE_VELOCITY = 3
    PROFILE_TORQUE = 4
    HOMING = 6
    INTERPOLATED_POSITION = 7
    CYCLIC_SYNCHRONOUS_POSITION = 8
    CYCLIC_SYNCHRONOUS_VELOCITY = 9
    CYCLIC_SYNCHRONOUS_TORQUE = 10


class SupportedDriveModes(IntFlag):
    """Bits of supported drive modes 0x6502."""

    PP = 1 << 0
    VL = 1 << 1
    PV = 1 << 2
    TQ = 1 << 3
    HM = 1 << 5
    IP = 1 << 6
    CSP = 1 << 7
    CSV = 1 << 8
    CST = 1 << 9


class QuickStopOption(IntEnum):
    """Values of quick stop option code 0x605A (0 and 1-4 end in SWITCH ON DISABLED, 5-8 stay)."""

    DISABLE_DRIVE_FUNCTION = 0
    SLOW_DOWN_RAMP = 1
    QUICK_STOP_RAMP = 2
    CURRENT_LIMIT = 3
    VOLTAGE_LIMIT = 4
    SLOW_DOWN_RAMP_STAY = 5
    QUICK_STOP_RAMP_STAY = 6
    CURRENT_LIMIT_STAY = 7
    VOLTAGE_LIMIT_STAY = 8

    @property
    def stays_in_quick_stop(self) -> bool:
        """True for 5-8: the drive remains in QUICK STOP ACTIVE once stopped."""
        return self >= QuickStopOption.SLOW_DOWN_RAMP_STAY


class FaultReactionOption(IntEnum):
    """Values of fault reaction option code 0x605E: how the drive stops before FAULT."""

    DISABLE_DRIVE_FUNCTION = 0  # torque off at once, the axis coasts
    SLOW_DOWN_RAMP = 1  # profile deceleration 0x6084
    QUICK_STOP_RAMP = 2  # quick stop deceleration 0x6085
    CURRENT_LIMIT = 3  # at the torque limit 0x6072
    VOLTAGE_LIMIT = 4  # at the voltage limit


class AbortConnectionOption(IntEnum):
    """Values of abort connection option code 0x6007: what the drive does in OPERATION ENABLED
    when the connection to its master is lost (heartbeat, RPDO deadline, NMT state change out
    of OPERATIONAL)."""

    NO_ACTION = 0
    FAULT = 1  # fault signal: the fault reaction 0x605E, then FAULT
    DISABLE_VOLTAGE = 2  # disable voltage command: torque off, SWITCH ON DISABLED
    QUICK_STOP = 3  # quick stop command: the quick stop 0x605A
