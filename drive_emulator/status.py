"""The statusword 0x6041 a CiA 402 drive reports, from its power state and its cycle."""

from __future__ import annotations

from drive_emulator.state_machine import PowerStateMachine
from protocols.cia402 import TARGET_TORQUE_USED, OperationMode, PowerState, Statusword

_VOLTAGE_AND_REMOTE = int(Statusword.VOLTAGE_ENABLED | Statusword.REMOTE)
_TARGET_TORQUE_USED = int(TARGET_TORQUE_USED)
_INTERNAL_LIMIT = int(Statusword.INTERNAL_LIMIT_ACTIVE)


def statusword(power: PowerStateMachine, mode_display: int, internal_limit: bool) -> int:
    """The state bits of ``power``, voltage enabled and remote once initialised, and in
    OPERATION ENABLED the CST bits: target torque used (mode 10 displayed in 0x6061) and the
    internal limit (the last target was clamped to 0x6072)."""
    bits = int(power.status_bits())
    if power.state is not PowerState.NOT_READY_TO_SWITCH_ON:
        bits |= _VOLTAGE_AND_REMOTE
    if power.torque_enabled:
        if mode_display == OperationMode.CYCLIC_SYNCHRONOUS_TORQUE:
            bits |= _TARGET_TORQUE_USED
        if internal_limit:
            bits |= _INTERNAL_LIMIT
    return bits
