"""Two emulated drives in one receive loop (host.serve, the XY stage's drive process), one of
them slow over a SYNC (an emulator descheduled, a slow plant step): the other's watchdogs go
by when frames arrived and when the host's answers went out, not by its neighbour's work.

The master is scripted on a small python-can bus of this module: its frames carry the times a
master on the wire would have sent them (a real-time master's 1 ms grid; a lockstep master's
answer a millisecond after the drives' last TPDO), so that a loaded host running this test
delays when they are read, never when they arrived. The nodes and their loop are the real ones.
"""

from __future__ import annotations

import time
from collections import deque

import can
from test_drive_node_support import RigidInertia, frame

from drive_emulator import host
from drive_emulator.node import DriveNode
from protocols.cia402 import PowerState

PERIOD = 0.001  # [s] 0x1006
SLOW = 0.08  # [s] node 1's (or 2's) work over one SYNC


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


class ScriptedMaster(can.BusABC):
    """The drives' bus with a master behind it: ``lockstep`` (RPDO1 to each drive, then SYNC,
    a millisecond after both drives' TPDO1 came) or real time (RPDO1s and SYNC every
    millisecond on the wall clock), for ``cycles`` cycles; a frame is received once its
    arrival time has come, stamped with it. ``sent``: every frame the drives sent."""

    def __init__(self, cycles: int, *, lockstep: bool) -> None:
        super().__init__(channel="scripted")
        self.cycles, self.lockstep = cycles, lockstep
        self.sent: list[can.Message] = []
        self._queue: deque[can.Message] = deque()
        self._cycle = 0
        self._next = time.time() + PERIOD  # [s, epoch] the next cycle's frames go out
        self._answered = 0  # TPDO1s of this cycle

    @property
    def done(self) -> bool:
        return self._cycle >= self.cycles and not self._queue

    def is_set(self) -> bool:
        """The stop signal of the loop: the script is over."""
        return self.done

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append(msg)
        if self.lockstep and msg.arbitration_id in (0x181, 0x182):
            self._answered += 1
            if self._answered == 2:
                self._next = time.time() + PERIOD

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = time.monotonic() + (timeout or 0.0)
        while True:
            now = time.time()
            if not self._queue and self._cycle < self.cycles and now >= self._next:
                stamp = self._next
                for msg in (_rpdo1(1), _rpdo1(2), frame(0x080)):
                    msg.timestamp = stamp
                    self._queue.append(msg)
                self._cycle += 1
                self._answered = 0
                self._next = float("inf") if self.lockstep else stamp + PERIOD
            if self._queue:
                return self._queue.popleft(), True
            if time.monotonic() >= deadline:
                return None, True
            time.sleep(0.0002)

    def emergencies(self) -> list[tuple[int, str]]:
        """The drives' EMCYs (COB-ID, data)."""
        emcy = (0x81, 0x82)
        return [(m.arbitration_id, m.data.hex(" ")) for m in self.sent if m.arbitration_id in emcy]


def test_a_drive_slow_over_a_sync_delays_no_arrival_its_neighbour_counts_from() -> None:
    """Real time, SYNC watchdog 20 periods (20.5 ms): node 1 takes 80 ms over the fifth SYNC,
    the SYNCs meanwhile queue up. Node 2 counts each from its arrival: no SYNC loss. Before,
    the SYNC's age was taken once, before node 1's work, and node 2 put its arrival 80 ms late
    (EMCY 0x8100 from node 2)."""
    nodes = _drives(slow=1, sync_loss_cycles=20, rpdo_deadline_ms=0)
    bus = ScriptedMaster(150, lockstep=False)
    host.serve(bus, nodes, bus)
    assert bus.done
    assert bus.emergencies() == []
    assert [node.power_state for node in nodes] == [PowerState.OPERATION_ENABLED] * 2


def test_a_lockstep_master_waiting_for_the_slow_drive_is_not_late_for_the_other() -> None:
    """Lockstep, RPDO1 deadline 40 ms: node 2 takes 80 ms over the fifth SYNC, so the master,
    waiting for both TPDO1s, sends node 1's next RPDO1 80 ms after node 1 answered. Node 1's
    deadline allows for the host's answer to that SYNC, not just its own: no EMCY. Before, the
    tick after it found node 1's RPDO1 80 ms old (EMCY 0x8250 from node 1)."""
    nodes = _drives(slow=2, sync_loss_cycles=0, rpdo_deadline_ms=40)
    bus = ScriptedMaster(20, lockstep=True)
    host.serve(bus, nodes, bus)
    assert bus.done
    assert bus.emergencies() == []
    assert [node.power_state for node in nodes] == [PowerState.OPERATION_ENABLED] * 2
