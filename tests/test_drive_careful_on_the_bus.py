"""The careful drive through real masters: canopen's (Network + BaseNode402 from the shipped
EDS, the node served by host.serve on a virtual bus) and ours (CiA402Link and the lockstep
master against the drive process, ``python -m hil drive``, over udp_loopback), and the bus
timestamps the SYNC watchdog counts from. Each case is one of issue 10's and failed before."""

from __future__ import annotations

import math
import signal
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
from hil.bus import BusConfig
from hil.link.cia402 import CiA402Link
from hil.link.cyclic import CyclicMaster
from hil.link.port import FramePort
from protocols.abort_codes import AbortCode
from protocols.cia402 import PowerState
from protocols.errors import SdoAbortError
from protocols.od import eds_path
from tests.bench_support import drive_process

SYNC_PERIOD = 0.01  # [s] canopen's SYNC thread
System = tuple[canopen.Network, canopen.BaseNode402, DriveNode, RigidInertia]


@pytest.fixture
def system() -> Iterator[System]:
    """The drive node served in a thread, a canopen master enabled in CST, SYNC running,
    the rotor turning at 500 per mille (1 N m)."""
    channel = unique_channel("careful-canopen")
    network = canopen.Network(can.Bus(interface="virtual", channel=channel))
    axis = RigidInertia()
    try:
        with eds_path() as eds:
            drive = canopen.BaseNode402(NODE_ID, str(eds))
        drive.TIMEOUT_SWITCH_STATE_FINAL = 5.0
        drive.TIMEOUT_SWITCH_STATE_SINGLE = 2.0
        network.add_node(drive)
        network.NOTIFIER_CYCLE = 0.05  # its receive wait: what its disconnect waits out
        network.connect()
        with served(DriveNode(NODE_ID, axis, sync_loss_cycles=300), channel) as node:
            drive.sdo[0x1017].raw = 50  # its heartbeat, so that canopen knows its NMT state
            assert drive.nmt.wait_for_heartbeat(timeout=2.0) == "PRE-OPERATIONAL"
            drive.tpdo.read(from_od=True)  # the EDS's default PDOs, which the drive has
            drive.rpdo.read(from_od=True)
            drive.setup_402_state_machine(read_pdos=False)
            drive.sdo[0x1006].raw = int(SYNC_PERIOD * 1e6)
            drive.nmt.state = "OPERATIONAL"
            network.sync.start(SYNC_PERIOD)
            drive.tpdo[1].wait_for_reception(timeout=2.0)
            drive.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
            drive.rpdo[1]["Target torque"].raw = 500
            drive.state = "OPERATION ENABLED"
            _wait(lambda: axis.velocity > 2.0, "the rotor did not turn")
            yield network, drive, node, axis
    finally:
        network.sync.stop()
        network.disconnect()
    assert_channel_closed(channel)


def _wait(condition: object, what: str, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():  # type: ignore[operator]
        assert time.monotonic() < deadline, what
        time.sleep(0.005)


def test_canopen_master_quick_stop_brakes_to_switch_on_disabled(system: System) -> None:
    """Controlword 0x0002 from canopen: the drive brakes the rotor itself (0x605A = 2) and ends
    in SWITCH ON DISABLED; before, it coasted in QUICK STOP ACTIVE (0x0217) for good. And its
    max torque refuses more than the amplifier's peak (abort 0x06090031)."""
    _, drive, _, axis = system
    drive.controlword = 0x0002
    _wait(lambda: drive.state == "SWITCH ON DISABLED", "the quick stop never completed")
    assert abs(axis.velocity) < 0.3
    assert min(axis.torques) < -1.0  # braked, not coasted
    with pytest.raises(canopen.SdoAbortedError) as refused:
        drive.sdo[0x6072].raw = 65535
    assert refused.value.code == AbortCode.VALUE_TOO_HIGH


def test_canopen_master_silence_faults_the_drive(system: System) -> None:
    """canopen's own heartbeat (node 1, every 10 ms, consumed by 0x1016:1 with 100 ms) stops:
    EMCY 0x8130 reaches canopen's EMCY consumer and the drive brakes to FAULT (0x6007 = 1)."""
    network, drive, node, axis = system
    heartbeat = network.send_periodic(0x701, b"\x05", 0.01)
    try:
        drive.sdo[0x1016][1].raw = (1 << 16) | 100
        time.sleep(0.05)
        assert node.power_state is PowerState.OPERATION_ENABLED
    finally:
        heartbeat.stop()
    emcy = drive.emcy.wait(0x8130, timeout=3.0)
    assert emcy is not None and emcy.code == 0x8130
    _wait(lambda: node.power_state is PowerState.FAULT, "no FAULT after the reaction")
    assert abs(axis.velocity) < 0.3


def test_canopen_master_rpdo_deadline_and_nmt_stop(system: System) -> None:
    """canopen sends RPDO1 every 10 ms against a 0x1400:5 deadline of 100 ms, then stops:
    EMCY 0x8250 and the drive faults; reset and enabled again, NMT STOPPED from canopen faults
    it too (0x6007 = 1): before, it kept the last torque."""
    _, drive, node, axis = system
    drive.sdo[0x1400][5].raw = 100
    drive.rpdo[1].start(0.01)
    time.sleep(0.1)
    drive.rpdo[1].stop()
    drive.rpdo[1].period = None  # else canopen takes it for periodic and sends no controlword
    emcy = drive.emcy.wait(0x8250, timeout=3.0)
    assert emcy is not None and emcy.code == 0x8250
    _wait(lambda: node.power_state is PowerState.FAULT, "no FAULT after the deadline")
    drive.sdo[0x1400][5].raw = 0
    drive.state = "SWITCH ON DISABLED"  # fault reset
    drive.rpdo[1]["Target torque"].raw = 500
    drive.state = "OPERATION ENABLED"
    _wait(lambda: axis.velocity > 2.0, "the rotor did not turn again")
    drive.nmt.state = "STOPPED"
    _wait(lambda: node.power_state is PowerState.FAULT, "NMT STOPPED kept the torque on")
    assert node.value(0x603F) == 0x8100
    assert abs(axis.velocity) < 0.3


def test_canopen_master_position_limit_brakes_before_it_and_lets_the_axis_back(
    system: System,
) -> None:
    """A software limit 0x607D:2 two radians ahead of the accelerating rotor, set by
    canopen: the drive faults on its braking distance (EMCY 0x8612) and its reaction stops the
    rotor at or before the limit (before, torque went off beyond it and the axis coasted on);
    reset and enabled again at rest by the limit with an inward torque, it runs back in."""
    _, drive, node, axis = system
    counts_per_rad = node.value(0x608F, 1) / (2.0 * math.pi)
    limit = int(node.value(0x6064)) + round(2.0 * counts_per_rad)
    drive.sdo[0x607D][2].raw = limit
    emcy = drive.emcy.wait(0x8612, timeout=3.0)
    assert emcy is not None and emcy.code == 0x8612
    _wait(lambda: node.power_state is PowerState.FAULT, "no FAULT after the reaction")
    stopped_at = int(node.value(0x6064))
    assert stopped_at <= limit  # never past it
    assert abs(axis.velocity) < 0.3 and min(axis.torques) < -1.0  # braked to rest
    drive.rpdo[1]["Target torque"].raw = -500
    drive.state = "SWITCH ON DISABLED"  # fault reset
    drive.state = "OPERATION ENABLED"
    _wait(lambda: axis.velocity < -2.0, "the rotor did not run back in")
    assert node.power_state is PowerState.OPERATION_ENABLED
    assert int(node.value(0x6064)) < stopped_at


def test_our_master_against_the_drive_process_when_it_stalls_or_dies() -> None:
    """Our link and lockstep master against the drive process, three of the issue's cases:
    1. 0x6072 refuses 65535 (abort 0x06090031); before, it took it.
    2. The drive process is stopped (SIGSTOP) while the master sends SYNC for 0.1 s and then
       goes quiet; 0.5 s later it runs on (SIGCONT) with those SYNCs queued in its socket. Its
       watchdog (0x2000 = 300 periods: 0.3 s) counts from their arrival (the kernel's stamps):
       the SYNC-loss EMCY 0x8100 comes at once; before, the queued SYNCs restarted it.
    3. Reset and enabled again, RPDO1's deadline 0x1400:5 = 100 ms: 700 per mille for 0.2 s,
       then SYNC alone: EMCY 0x8250 reaches the link and the drive brakes to FAULT; before,
       it kept the 700 per mille with SYNC arriving."""
    rate = 1000.0
    config = BusConfig.for_trial()
    with drive_process(config) as emulator, config.open() as bus:
        assert emulator.proc is not None
        link = CiA402Link(FramePort(bus), 1, sync_loss_cycles=300)
        link.connect()
        link.configure(1.0 / rate)
        link.sdo.write(0x1400, 5, 0)  # the RPDO deadline the link set, off: case 2 is 0x2000's
        with pytest.raises(SdoAbortError) as refused:
            link.sdo.write(0x6072, 0, 65535)
        assert refused.value.code == AbortCode.VALUE_TOO_HIGH
        link.enable()
        master = CyclicMaster(link.port, [link], period=1.0 / rate)
        master.run(lambda k, fb: [0.0], 50)
        emulator.proc.send_signal(signal.SIGSTOP)
        try:
            for _ in range(100):
                link.port.send(0x080, b"")
                time.sleep(0.001)
            time.sleep(0.5)
        finally:
            emulator.proc.send_signal(signal.SIGCONT)
        woke = time.monotonic()
        assert link.port.wait_for(lambda: bool(link.emergencies), 2.0)
        late = time.monotonic() - woke
        assert [e.error_code for e in link.emergencies] == [0x8100]
        assert late < 0.15  # at once, not 0.3 s after the queue was drained

        link.sdo.write(0x2000, 0, 10_000)  # the watchdog out of the way (10 s)
        link.sdo.write(0x1400, 5, 100)  # a loaded host's master may be 20 ms late
        link.enable()  # fault reset, then enabled
        info = link.info
        assert info is not None
        push = 0.7 * info.rated_torque * 2.0 * math.pi / info.lead  # 700 per mille, at the nut
        assert master.run(lambda k, fb: [push], 200).aborted == ""
        deadline = time.monotonic() + 3.0
        while 0x8250 not in [e.error_code for e in link.emergencies]:  # SYNC alone, 1 ms apart
            link.port.send(0x080, b"")
            link.port.wait_for(lambda: False, 0.001)
            assert time.monotonic() < deadline, "no EMCY 0x8250"
        deadline = time.monotonic() + 5.0
        while link.power_state() is not PowerState.FAULT:
            link.port.send(0x080, b"")
            assert time.monotonic() < deadline, "no FAULT"
        assert link.sdo.read_int(0x603F) == 0x8250


def test_udp_loopback_stamps_a_frame_with_its_arrival_not_its_reading() -> None:
    """On a bus opened with ``arrival_stamps`` (the drive process's), a frame read 0.2 s after it
    arrived keeps its arrival time (SO_TIMESTAMPNS): what lets a receiver behind on its queue
    tell when each frame came."""
    config = BusConfig.for_trial()
    stamped = config.with_extra(arrival_stamps=True)  # as the drive process opens its bus
    with config.open() as sender, stamped.open() as receiver:
        # Linux turns its receive stamping on a moment after the first socket asks for it
        # (a deferred switch): a trial's buses are open long before their first SYNC
        sender.send(can.Message(arbitration_id=0x080, data=b"", is_extended_id=False))
        assert receiver.recv(timeout=1.0) is not None
        time.sleep(0.05)
        sent = time.time()
        sender.send(can.Message(arbitration_id=0x080, data=b"", is_extended_id=False))
        time.sleep(0.2)
        msg = receiver.recv(timeout=1.0)
    assert msg is not None and msg.arbitration_id == 0x080
    assert msg.timestamp - sent < 0.05
