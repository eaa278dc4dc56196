"""Two emulated drives in one receive loop (host.serve, the XY stage's drive process), one of
them slow over a SYNC (an emulator descheduled, a slow plant step): the other's watchdogs go
by when frames arrived and when the host's answers went out, not by its neighbour's work.

Real python-can virtual buses: the drives' loop in a thread, the master in this one. The
master's bus keeps the stamps it gives its frames (``preserve_timestamps``): the times a master
on the wire sends them (a real-time master's 1 ms grid; a lockstep master's answer when it
sends it), so that a loaded host running this test delays when they are read, not when they
arrived; the drives stop with the master's last cycle, so its silence after it is never
judged. The margins (a 200 ms stall against 50 ms watchdogs) leave a loaded host's thread
scheduling far inside them.
"""

from __future__ import annotations

import threading
import time
import uuid

import can
from test_drive_node_support import RigidInertia, frame

from drive_emulator import host
from drive_emulator.node import DriveNode
from protocols.cia402 import PowerState

PERIOD = 0.001  # [s] 0x1006
SLOW = 0.2  # [s] node 1's (or 2's) work over one SYNC
TPDO1 = (0x181, 0x182)
EMCY = (0x81, 0x82)


class SlowAxis(RigidInertia):
    """A rotor whose ``slow_step``-th plant step (counted from 1) takes ``SLOW`` of wall time."""

    def __init__(self, slow_step: int = 0) -> None:
        super().__init__()
        self.slow_step = slow_step

    def advance(self, period: float) -> None:
        if len(self.periods) + 1 == self.slow_step:
            time.sleep(SLOW)
        super().advance(period)


def _rpdo1(node_id: int, controlword: int = 0x0F) -> can.Message:
    return frame(0x200 + node_id, controlword.to_bytes(2, "little") + (100).to_bytes(2, "little"))


def _drives(slow: int, sync_loss_cycles: int, rpdo_deadline_ms: int) -> list[DriveNode]:
    """Nodes 1 and 2, operational, enabled in CST by RPDO1 (pure calls, before the loop);
    node ``slow``'s fifth plant step takes ``SLOW``."""
    nodes = [DriveNode(n, SlowAxis(5 if n == slow else 0)) for n in (1, 2)]
    for node in nodes:
        node.boot()
        n = node.node_id
        for index, sub, value, size in (
            (0x1006, 0, round(PERIOD * 1e6), 4),
            (0x6060, 0, 10, 1),
            (0x2000, 0, sync_loss_cycles, 2),
            (0x1400, 5, rpdo_deadline_ms, 2),
        ):
            raw = value.to_bytes(size, "little")
            request = bytes((0x23 | ((4 - size) << 2), index & 0xFF, index >> 8, sub)) + raw
            assert node.handle(frame(0x600 + n, request.ljust(8, b"\x00")))[0].data[0] == 0x60
        node.handle(frame(0x000, [0x01, n]))
        for controlword in (0x06, 0x07, 0x0F):
            node.handle(_rpdo1(n, controlword))
        assert node.power_state is PowerState.OPERATION_ENABLED
    return nodes


def _master(nodes: list[DriveNode], cycles: int, *, lockstep: bool) -> list[can.Message]:
    """The drives served by host.serve in a thread; this thread their master for ``cycles``
    cycles: ``lockstep`` (RPDO1 to each drive, then SYNC, a millisecond after both drives'
    TPDO1 came) or real time (RPDO1s and SYNC stamped on a 1 ms grid). Every frame the drives
    sent, in order."""
    channel = f"host-arrivals-{uuid.uuid4().hex}"
    drives_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    master = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    stop = threading.Event()
    serving = threading.Thread(target=host.serve, args=(drives_bus, nodes, stop), name="drives")
    received: list[can.Message] = []
    serving.start()
    try:
        due = time.time() + PERIOD
        for _ in range(cycles):
            while (late := due - time.time()) > 0:
                time.sleep(late)
            stamp = time.time() if lockstep else due
            for msg in (_rpdo1(1), _rpdo1(2), frame(0x080)):
                msg.timestamp = stamp
                master.send(msg)
            due += PERIOD
            answered: set[int] = set()
            give_up = time.monotonic() + 5.0
            while lockstep and len(answered) < 2:
                msg = master.recv(timeout=0.01)
                assert time.monotonic() < give_up, "no TPDO1 from both drives"
                if msg is not None:
                    received.append(msg)
                    answered |= {msg.arbitration_id} & set(TPDO1)
                    due = time.time() + PERIOD
        # the drives stop with the master's last cycle: a master silent after it would be a
        # SYNC loss once the watchdog's 50 ms pass (a loaded host's pause before this thread
        # ends them is no part of the test); what they sent is in this bus's queue
        stop.set()
        serving.join(timeout=5.0)
        assert not serving.is_alive()
        while (msg := master.recv(timeout=0.0)) is not None:
            received.append(msg)
    finally:
        stop.set()
        serving.join(timeout=5.0)
        master.shutdown()
        drives_bus.shutdown()
    return received


def _emergencies(frames: list[can.Message]) -> list[tuple[int, str]]:
    return [(m.arbitration_id, m.data.hex(" ")) for m in frames if m.arbitration_id in EMCY]


def test_a_drive_slow_over_a_sync_delays_no_arrival_its_neighbour_counts_from() -> None:
    """Real time, SYNC watchdog 50 periods (50.5 ms): node 1 takes 200 ms over the fifth
    SYNC, the SYNCs meanwhile queue up. Node 2 counts each from its arrival: no SYNC loss.
    Before, the SYNC's age was taken once, before node 1's work, and node 2 put its arrival
    200 ms late (EMCY 0x8100 from node 2). The 600 frames queued are more than the loop drains
    before a tick (host.MAX_BACKLOG): that tick judges as of the last frame it handled; before,
    as of the time, with on-time SYNCs still unread (EMCY 0x8100 from node 1)."""
    nodes = _drives(slow=1, sync_loss_cycles=50, rpdo_deadline_ms=0)
    frames = _master(nodes, 300, lockstep=False)
    assert _emergencies(frames) == []
    assert [node.power_state for node in nodes] == [PowerState.OPERATION_ENABLED] * 2


def test_a_lockstep_master_waiting_for_the_slow_drive_is_not_late_for_the_other() -> None:
    """Lockstep, RPDO1 deadline 100 ms: node 2 takes 200 ms over the fifth SYNC, so the master,
    waiting for both TPDO1s, sends node 1's next RPDO1 200 ms after node 1 answered. Node 1's
    deadline allows for the host's answer to that SYNC, not just its own: no EMCY. Before, the
    tick after it found node 1's RPDO1 200 ms old (EMCY 0x8250 from node 1)."""
    nodes = _drives(slow=2, sync_loss_cycles=0, rpdo_deadline_ms=100)
    frames = _master(nodes, 20, lockstep=True)
    assert _emergencies(frames) == []
    assert sum(m.arbitration_id in TPDO1 for m in frames) == 2 * 20
    assert [node.power_state for node in nodes] == [PowerState.OPERATION_ENABLED] * 2
