"""A third-party master (canopen's Network + BaseNode402, built from the shipped EDS) drives the
emulated drive over a virtual bus: NMT, SDO, PDO setup, CiA 402 state machine, CST torque."""

from __future__ import annotations

import time
from collections.abc import Iterator

import can
import canopen
import pytest
from test_drive_node_support import (
    NODE_ID,
    RigidInertia,
    assert_channel_closed,
    served,
    unique_channel,
)

from drive_emulator.node import DriveNode
from protocols.cia402 import PowerState
from protocols.od import eds_path

SYNC_PERIOD = 0.01  # [s]


@pytest.fixture
def system() -> Iterator[tuple[canopen.Network, canopen.BaseNode402, DriveNode, RigidInertia]]:
    """The drive node served by host.serve in a thread, and a connected canopen master."""
    channel = unique_channel("canopen-master")
    master_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    axis = RigidInertia()
    network = canopen.Network(master_bus)
    try:
        with eds_path() as eds:
            drive = canopen.BaseNode402(NODE_ID, str(eds))
        network.add_node(drive)
        network.connect()
        # the SYNC watchdog at 3 s (300 periods): canopen's SYNC thread, its SDO client and the
        # drive share one GIL here, which a loaded host can stall; the watchdog is not tested here
        with served(DriveNode(NODE_ID, axis, sync_loss_cycles=300), channel) as node:
            yield network, drive, node, axis
    finally:
        network.sync.stop()
        network.disconnect()  # stops the notifier, shuts the master bus down
    assert_channel_closed(channel)


def test_canopen_master_reaches_operation_enabled_in_cst(
    system: tuple[canopen.Network, canopen.BaseNode402, DriveNode, RigidInertia],
) -> None:
    network, drive, node, axis = system

    # heartbeat so that the master's NMT view follows the node
    drive.sdo[0x1017].raw = 20
    assert drive.nmt.wait_for_heartbeat(timeout=1.0) == "PRE-OPERATIONAL"

    # identity, supported modes, device name (segmented upload)
    assert drive.sdo[0x1000].raw == 0x00020192
    assert drive.sdo[0x1018][1].raw == 0x00000000
    assert drive.sdo[0x1018][2].raw == 0x00000402
    assert drive.sdo[0x1018][3].raw == 0x00010000
    assert drive.sdo[0x1018][4].raw == 0x00000001
    assert drive.sdo[0x6502].raw == 0x00000200
    assert drive.is_op_mode_supported("CYCLIC SYNCHRONOUS TORQUE")
    assert drive.sdo[0x1008].raw == "Friction HIL emulated CiA 402 servo drive"
    assert drive.sdo[0x6076].raw == 2000  # rated torque [mN m]

    # PDO configuration read back through SDO, cycle period set for the SYNC we will produce
    drive.setup_402_state_machine(read_pdos=True)
    assert drive.tpdo[1].cob_id == 0x180 + NODE_ID and drive.tpdo[1].trans_type == 1
    assert [v.index for v in drive.tpdo[1]] == [0x6041, 0x6064]
    assert [v.index for v in drive.tpdo[2]] == [0x606C, 0x6077]
    assert [v.index for v in drive.rpdo[1]] == [0x6040, 0x6071]
    drive.sdo[0x1006].raw = int(SYNC_PERIOD * 1e6)

    # NMT operational, SYNC running
    drive.nmt.state = "OPERATIONAL"
    deadline = time.monotonic() + 1.0
    while drive.nmt.wait_for_heartbeat(timeout=1.0) != "OPERATIONAL":
        assert time.monotonic() < deadline
    network.sync.start(SYNC_PERIOD)
    drive.tpdo[1].wait_for_reception(timeout=1.0)
    assert drive.state == "SWITCH ON DISABLED"
    assert drive.statusword == 0x0250

    # mode 10 (by SDO: 0x6060 is not mapped), then the power state machine by RPDO1
    drive.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
    assert drive.sdo[0x6061].raw == 10
    assert drive.op_mode == "CYCLIC SYNCHRONOUS TORQUE"
    drive.state = "OPERATION ENABLED"
    assert drive.state == "OPERATION ENABLED"
    assert node.power_state is PowerState.OPERATION_ENABLED
    drive.check_statusword()
    assert drive.statusword == 0x1237

    # a positive torque moves the axis; position comes back in TPDO1 and by SDO
    drive.rpdo[1]["Target torque"].raw = 250  # 0.5 N m
    drive.rpdo[1].transmit()
    deadline = time.monotonic() + 3.0
    while drive.tpdo_values.get(0x6064, 0) <= 100:
        assert time.monotonic() < deadline, "position did not come back"
        drive.tpdo[1].wait_for_reception(timeout=0.5)
    assert drive.sdo[0x6064].raw > 100
    assert drive.tpdo_values[0x606C] > 0
    assert drive.tpdo_values[0x6077] == 250
    assert max(axis.torques) == pytest.approx(0.5)

    # and back to a safe state
    drive.rpdo[1]["Target torque"].raw = 0
    drive.state = "SWITCH ON DISABLED"
    assert node.power_state is PowerState.SWITCH_ON_DISABLED
