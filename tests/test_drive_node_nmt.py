"""NMT slave, boot-up and heartbeat producer: golden byte traces."""

from __future__ import annotations

import pytest
from test_drive_node_support import (
    NODE_ID,
    Harness,
    ManualClock,
    RigidInertia,
    frame,
    sdo,
    trace,
)

from drive_emulator.nmt import NmtAction, NmtSlave
from drive_emulator.node import DriveNode
from protocols.cia402 import PowerState
from protocols.codec import NmtCommand, NmtState

HB = 0x700 + NODE_ID


@pytest.fixture
def harness() -> Harness:
    return Harness()


def test_boot_up_message(harness: Harness) -> None:
    assert harness.boot == [(HB, "00")]
    assert harness.node.nmt_state is NmtState.PRE_OPERATIONAL
    assert harness.node.boot() == []  # idempotent


def test_nothing_is_processed_before_boot() -> None:
    node = DriveNode(NODE_ID, RigidInertia(), clock=ManualClock())
    assert node.nmt_state is None
    assert node.power_state is PowerState.NOT_READY_TO_SWITCH_ON
    assert node.statusword == 0x0000
    assert node.handle(sdo(0x40, 0x00, 0x10, 0x00)) == []
    assert node.handle(frame(0x000, [0x01, NODE_ID])) == []
    assert node.tick() == []
    assert trace(node.boot()) == [(HB, "00")]
    assert node.statusword == 0x0250


def test_nmt_commands_and_heartbeat_states(harness: Harness) -> None:
    assert harness.write(0x1017, 0, 100, 2) == [(0x585, "60 17 10 00 00 00 00 00")]
    assert harness.tick(0.099) == []
    assert harness.tick(0.001) == [(HB, "7f")]  # pre-operational
    assert harness.start() == []
    assert harness.node.nmt_state is NmtState.OPERATIONAL
    assert harness.tick(0.1) == [(HB, "05")]
    assert harness.send(0x000, [0x02, NODE_ID]) == []
    assert harness.tick(0.1) == [(HB, "04")]  # stopped: heartbeat still goes out
    assert harness.send(0x000, [0x80, 0x00]) == []  # broadcast enter pre-operational
    assert harness.tick(0.1) == [(HB, "7f")]
    assert harness.send(0x000, [0x01, 0x00]) == []  # broadcast start
    assert harness.tick(0.1) == [(HB, "05")]


def test_heartbeat_disabled_by_default_and_no_burst_after_a_stall(harness: Harness) -> None:
    assert harness.tick(10.0) == []
    harness.write(0x1017, 0, 10, 2)
    assert harness.tick(1.0) == [(HB, "7f")]  # one, not a hundred
    assert harness.tick(0.004) == []
    assert harness.tick(0.006) == [(HB, "7f")]
    harness.write(0x1017, 0, 0, 2)
    assert harness.tick(1.0) == []


def test_commands_for_other_nodes_and_malformed_nmt_are_ignored(harness: Harness) -> None:
    assert harness.send(0x000, [0x01, NODE_ID + 1]) == []
    assert harness.send(0x000, [0x01]) == []
    assert harness.send(0x000, [0x01, NODE_ID, 0x00]) == []
    assert harness.send(0x000, [0x42, NODE_ID]) == []
    assert harness.send(0x000, [0x01, 0xFF]) == []
    assert harness.node.nmt_state is NmtState.PRE_OPERATIONAL


def test_pdos_only_in_operational(harness: Harness) -> None:
    assert harness.sync() == []  # pre-operational: SYNC consumed, no TPDO
    assert harness.send(0x205, [0x06, 0x00, 0x00, 0x00]) == []
    assert harness.node.power_state is PowerState.SWITCH_ON_DISABLED  # RPDO ignored
    harness.start()
    assert harness.send(0x205, [0x06, 0x00, 0x00, 0x00]) == []
    assert harness.node.power_state is PowerState.READY_TO_SWITCH_ON
    assert [cob for cob, _ in harness.sync()] == [0x185, 0x285]
    harness.send(0x000, [0x02, NODE_ID])
    assert harness.sync() == []  # stopped: no TPDO, but the drive's cycle keeps the SYNC's pace
    assert len(harness.axis.periods) == 3


def test_reset_communication_reloads_communication_objects_only(harness: Harness) -> None:
    harness.write(0x1017, 0, 50, 2)
    harness.write(0x6060, 0, 10, 1)
    harness.start()
    assert harness.send(0x000, [0x82, NODE_ID]) == [(HB, "00")]
    assert harness.node.nmt_state is NmtState.PRE_OPERATIONAL
    assert harness.node.value(0x1017) == 0
    assert harness.node.value(0x6060) == 10


def test_reset_node_reloads_everything_and_restarts_the_drive(harness: Harness) -> None:
    harness.write(0x6060, 0, 10, 1)
    harness.write(0x6040, 0, 0x06, 2)
    assert harness.node.power_state is PowerState.READY_TO_SWITCH_ON
    assert harness.send(0x000, [0x81, 0x00]) == [(HB, "00")]
    assert harness.node.value(0x6060) == 0
    assert harness.node.value(0x6072) == 3000  # motor data from the axis again
    assert harness.node.power_state is PowerState.SWITCH_ON_DISABLED
    assert harness.node.statusword == 0x0250


def test_sync_loss_limit_survives_resets_like_a_stored_parameter() -> None:
    h = Harness(sync_loss_cycles=7)
    assert h.node.value(0x2000) == 7
    h.write(0x2000, 0, 9, 1)
    h.send(0x000, [0x81, NODE_ID])
    assert h.node.value(0x2000) == 7


def test_pure_nmt_slave() -> None:
    nmt = NmtSlave(3)
    assert nmt.state is None and not nmt.sdo_allowed
    assert nmt.command(NmtCommand.START, 3) is NmtAction.NONE
    assert nmt.state is None  # not booted: commands ignored
    nmt.boot()
    assert nmt.state is NmtState.PRE_OPERATIONAL and nmt.sdo_allowed and not nmt.pdo_allowed
    nmt.command(NmtCommand.START, 0)
    assert nmt.pdo_allowed
    nmt.command(NmtCommand.STOP, 3)
    assert nmt.state is NmtState.STOPPED and not nmt.sdo_allowed and not nmt.emcy_allowed
    assert nmt.command(NmtCommand.RESET_COMMUNICATION, 3) is NmtAction.RESET_COMMUNICATION
    assert nmt.state is None
    nmt.boot()
    assert nmt.command(NmtCommand.RESET_NODE, 4) is NmtAction.NONE
    assert nmt.command(NmtCommand.RESET_NODE, 3) is NmtAction.RESET_APPLICATION


def test_reset_node_clears_a_fault(harness: Harness) -> None:
    harness.write(0x6060, 0, 10, 1)
    for controlword in (0x06, 0x07, 0x0F):
        harness.write(0x6040, 0, controlword, 2)
    harness.sync()
    harness.tick(1.0)  # SYNC loss
    harness.tick()
    assert harness.node.power_state is PowerState.FAULT
    assert harness.node.value(0x603F) == 0x8100
    harness.send(0x000, [0x82, NODE_ID])  # reset communication keeps the fault
    assert harness.node.power_state is PowerState.FAULT
    assert harness.node.value(0x1001) == 0x11
    assert harness.send(0x000, [0x81, NODE_ID]) == [(HB, "00")]
    assert harness.node.power_state is PowerState.SWITCH_ON_DISABLED
    assert (harness.node.value(0x603F), harness.node.value(0x1001)) == (0, 0)


@pytest.mark.parametrize("node_id", [0, 128, -1])
def test_invalid_node_id_is_refused(node_id: int) -> None:
    with pytest.raises(ValueError):
        DriveNode(node_id, RigidInertia())
