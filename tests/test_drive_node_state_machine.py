"""The CiA 402 power state machine: every transition, with the exact statusword values.

Statusword values the drive reports (bit 4 voltage enabled and bit 9 remote are set in every
state after initialisation; bit 12 in OPERATION ENABLED with mode 10):
NOT READY 0x0000, SWITCH ON DISABLED 0x0250, READY TO SWITCH ON 0x0231, SWITCHED ON 0x0233,
OPERATION ENABLED 0x0237 (0x1237 in CST), QUICK STOP ACTIVE 0x0217 (0x0617 once stopped with
options 5-8), FAULT REACTION ACTIVE 0x021F, FAULT 0x0218.
"""

from __future__ import annotations

import pytest
from test_drive_node_support import Harness

from drive_emulator.state_machine import PowerStateMachine
from protocols.cia402 import PowerState, QuickStopOption

S = PowerState
Q2 = QuickStopOption.QUICK_STOP_RAMP
Q6 = QuickStopOption.QUICK_STOP_RAMP_STAY

SOD, RTSO, SO, OE, OE_CST = 0x0250, 0x0231, 0x0233, 0x0237, 0x1237
QSA, QSA_STOPPED, FRA, FAULT = 0x0217, 0x0617, 0x021F, 0x0218


@pytest.fixture
def harness() -> Harness:
    return Harness()


def machine_in(state: PowerState, option: QuickStopOption = Q2) -> PowerStateMachine:
    """A pure state machine driven into ``state`` by controlwords."""
    machine = PowerStateMachine()
    machine.initialise()
    path = {
        S.SWITCH_ON_DISABLED: (),
        S.READY_TO_SWITCH_ON: (0x06,),
        S.SWITCHED_ON: (0x06, 0x07),
        S.OPERATION_ENABLED: (0x06, 0x07, 0x0F),
        S.QUICK_STOP_ACTIVE: (0x06, 0x07, 0x0F, 0x02),
    }[state]
    for controlword in path:
        machine.controlword(controlword, option)
    assert machine.state is state
    return machine


# -- the pure machine ------------------------------------------------------------------------


def test_starts_not_ready_and_initialises_to_switch_on_disabled() -> None:
    machine = PowerStateMachine()
    assert machine.state is S.NOT_READY_TO_SWITCH_ON
    assert machine.status_bits() == 0x0000
    assert machine.controlword(0x06, Q2) == ()  # not processed before initialisation
    assert machine.initialise() == (1,)
    assert machine.state is S.SWITCH_ON_DISABLED
    assert machine.status_bits() == 0x0040
    assert machine.initialise() == ()


@pytest.mark.parametrize(
    ("start", "controlword", "end", "transitions"),
    [
        (S.SWITCH_ON_DISABLED, 0x06, S.READY_TO_SWITCH_ON, (2,)),
        (S.SWITCH_ON_DISABLED, 0x07, S.SWITCH_ON_DISABLED, ()),
        (S.SWITCH_ON_DISABLED, 0x0F, S.SWITCH_ON_DISABLED, ()),
        (S.READY_TO_SWITCH_ON, 0x07, S.SWITCHED_ON, (3,)),
        (S.READY_TO_SWITCH_ON, 0x0F, S.OPERATION_ENABLED, (3, 4)),
        (S.READY_TO_SWITCH_ON, 0x00, S.SWITCH_ON_DISABLED, (7,)),
        (S.READY_TO_SWITCH_ON, 0x02, S.SWITCH_ON_DISABLED, (7,)),
        (S.SWITCHED_ON, 0x0F, S.OPERATION_ENABLED, (4,)),
        (S.SWITCHED_ON, 0x06, S.READY_TO_SWITCH_ON, (6,)),
        (S.SWITCHED_ON, 0x00, S.SWITCH_ON_DISABLED, (10,)),
        (S.SWITCHED_ON, 0x02, S.SWITCH_ON_DISABLED, (10,)),
        (S.OPERATION_ENABLED, 0x07, S.SWITCHED_ON, (5,)),
        (S.OPERATION_ENABLED, 0x06, S.READY_TO_SWITCH_ON, (8,)),
        (S.OPERATION_ENABLED, 0x00, S.SWITCH_ON_DISABLED, (9,)),
        (S.OPERATION_ENABLED, 0x02, S.QUICK_STOP_ACTIVE, (11,)),
        (S.OPERATION_ENABLED, 0x0F, S.OPERATION_ENABLED, ()),
        (S.QUICK_STOP_ACTIVE, 0x00, S.SWITCH_ON_DISABLED, (12,)),
        (S.QUICK_STOP_ACTIVE, 0x0F, S.QUICK_STOP_ACTIVE, ()),  # option 2: no transition 16
        (S.QUICK_STOP_ACTIVE, 0x06, S.QUICK_STOP_ACTIVE, ()),
    ],
)
def test_level_commands(
    start: PowerState, controlword: int, end: PowerState, transitions: tuple[int, ...]
) -> None:
    machine = machine_in(start)
    assert machine.controlword(controlword, Q2) == transitions
    assert machine.state is end


def test_dont_care_bits_do_not_change_the_command() -> None:
    machine = machine_in(S.SWITCH_ON_DISABLED)
    assert machine.controlword(0x0E | 0x0100, Q2) == (2,)  # shutdown with bit 3 and halt set
    machine = machine_in(S.OPERATION_ENABLED)
    assert machine.controlword(0x0B, Q2) == (11,)  # quick stop with bits 0 and 3 set


def test_quick_stop_options() -> None:
    machine = machine_in(S.OPERATION_ENABLED)
    assert machine.controlword(0x02, QuickStopOption.DISABLE_DRIVE_FUNCTION) == (11, 12)
    assert machine.state is S.SWITCH_ON_DISABLED

    machine = machine_in(S.QUICK_STOP_ACTIVE)
    assert machine.quick_stop_complete(Q2) == (12,)
    assert machine.state is S.SWITCH_ON_DISABLED

    machine = machine_in(S.QUICK_STOP_ACTIVE, Q6)
    assert machine.status_bits() == 0x0007
    assert machine.quick_stop_complete(Q6) == ()
    assert machine.state is S.QUICK_STOP_ACTIVE
    assert machine.status_bits() == 0x0407  # target reached: stopped
    assert machine.controlword(0x0F, Q6) == (16,)
    assert machine.state is S.OPERATION_ENABLED


@pytest.mark.parametrize(
    "start",
    [
        S.NOT_READY_TO_SWITCH_ON,
        S.SWITCH_ON_DISABLED,
        S.READY_TO_SWITCH_ON,
        S.SWITCHED_ON,
        S.OPERATION_ENABLED,
        S.QUICK_STOP_ACTIVE,
    ],
)
def test_fault_from_any_state(start: PowerState) -> None:
    machine = PowerStateMachine() if start is S.NOT_READY_TO_SWITCH_ON else machine_in(start)
    assert machine.fault() == (13,)
    assert machine.state is S.FAULT_REACTION_ACTIVE
    assert machine.status_bits() == 0x000F
    assert not machine.torque_enabled
    assert machine.fault() == ()
    assert machine.controlword(0x80, Q2) == ()  # no reset during the reaction
    assert machine.fault_reaction_complete() == (14,)
    assert machine.state is S.FAULT
    assert machine.status_bits() == 0x0008


def test_fault_reset_acts_on_the_rising_edge_of_bit_7_only() -> None:
    machine = machine_in(S.OPERATION_ENABLED)
    machine.controlword(0x8F, Q2)  # bit 7 high before the fault
    machine.fault()
    machine.fault_reaction_complete()
    assert machine.controlword(0x8F, Q2) == ()  # still high: no edge
    assert machine.controlword(0x0F, Q2) == ()  # level commands do nothing in FAULT
    assert machine.state is S.FAULT
    assert machine.controlword(0x80, Q2) == (15,)
    assert machine.state is S.SWITCH_ON_DISABLED
    assert machine.controlword(0x86, Q2) == ()  # bit 7 set: no level command either
    assert machine.controlword(0x06, Q2) == (2,)


# -- the node, exact statusword values ------------------------------------------------------


def write_cw(harness: Harness, controlword: int) -> int:
    assert harness.write(0x6040, 0, controlword, 2) == [(0x585, "60 40 60 00 00 00 00 00")]
    return harness.node.statusword


def test_node_statusword_after_boot(harness: Harness) -> None:
    assert harness.node.statusword == SOD
    assert harness.sdo(0x40, 0x41, 0x60, 0x00) == [(0x585, "4b 41 60 00 50 02 00 00")]


def test_node_statusword_along_every_controlled_transition(harness: Harness) -> None:
    assert write_cw(harness, 0x06) == RTSO  # 2
    assert write_cw(harness, 0x07) == SO  # 3
    assert write_cw(harness, 0x0F) == OE  # 4 (mode 0: bit 12 clear)
    assert write_cw(harness, 0x07) == SO  # 5
    assert write_cw(harness, 0x06) == RTSO  # 6
    assert write_cw(harness, 0x00) == SOD  # 7
    assert write_cw(harness, 0x06) == RTSO
    assert write_cw(harness, 0x02) == SOD  # 7 by quick stop
    write_cw(harness, 0x06)
    assert write_cw(harness, 0x0F) == OE  # 3 + 4
    assert write_cw(harness, 0x06) == RTSO  # 8
    write_cw(harness, 0x0F)
    assert write_cw(harness, 0x00) == SOD  # 9
    write_cw(harness, 0x06)
    write_cw(harness, 0x07)
    assert write_cw(harness, 0x00) == SOD  # 10
    write_cw(harness, 0x06)
    write_cw(harness, 0x07)
    assert write_cw(harness, 0x02) == SOD  # 10 by quick stop
    write_cw(harness, 0x06)
    write_cw(harness, 0x0F)
    assert write_cw(harness, 0x02) == QSA  # 11
    assert write_cw(harness, 0x00) == SOD  # 12 by disable voltage


def test_node_statusword_in_cst(harness: Harness) -> None:
    harness.enable_cst()
    assert harness.node.statusword == OE_CST
    assert harness.node.value(0x6061) == 10


def test_node_quick_stop_ends_at_standstill_with_option_2(harness: Harness) -> None:
    """The drive brakes the turning axis itself along 0x6085 (half of what the peak torque
    gives: 300 rad/s^2 here), then stands still 0x6070 (10 ms) inside 0x606F and goes to
    SWITCH ON DISABLED (12)."""
    harness.enable_cst()
    harness.axis.velocity = 3.0  # [rad/s]
    harness.sync()  # measured
    assert write_cw(harness, 0x02) == QSA
    cycles = 0
    while harness.node.statusword == QSA:
        harness.sync()
        cycles += 1
        assert cycles < 100
    assert harness.node.statusword == SOD  # 12, automatic
    assert abs(harness.axis.velocity) < 0.3  # inside the deadband 0x606F
    # 3 rad/s at 300 rad/s^2: 10 cycles of ramp, then the 10 ms window (a cycle or two of lag)
    assert 20 <= cycles <= 24


def test_node_quick_stop_stays_with_option_6_and_reenables(harness: Harness) -> None:
    assert harness.write(0x605A, 0, 6, 2) == [(0x585, "60 5a 60 00 00 00 00 00")]
    harness.enable_cst()
    assert write_cw(harness, 0x02) == QSA
    for _ in range(10):  # standing inside 0x606F for 0x6070 = 10 ms
        harness.sync()
    assert harness.node.statusword == QSA_STOPPED
    assert write_cw(harness, 0x0F) == OE_CST  # 16


def test_node_quick_stop_option_0_disables_at_once(harness: Harness) -> None:
    harness.write(0x605A, 0, 0, 2)
    harness.enable_cst()
    assert write_cw(harness, 0x02) == SOD  # 11 + 12


def test_node_fault_reaction_fault_and_reset(harness: Harness) -> None:
    harness.enable_cst()
    harness.sync()  # arms the SYNC watchdog (100 periods of 1 ms by default)
    emcy = harness.tick(0.2)
    assert emcy == [(0x85, "00 81 11 01 c8 00 00 00")]  # 0x8100, SYNC loss, 200 periods
    assert harness.node.statusword == FRA  # 13
    harness.tick()
    assert harness.node.statusword == FAULT  # 14
    assert harness.node.value(0x603F) == 0x8100
    assert write_cw(harness, 0x0F) == FAULT  # level commands do nothing
    reset = harness.write(0x6040, 0, 0x80, 2)
    assert reset == [(0x85, "00 00 00 00 00 00 00 00"), (0x585, "60 40 60 00 00 00 00 00")]
    assert harness.node.statusword == SOD  # 15
    assert harness.node.value(0x603F) == 0
    assert harness.node.value(0x1001) == 0
