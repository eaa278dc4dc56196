"""Malformed and unexpected traffic never crashes the node; a flood does not stall it."""

from __future__ import annotations

import random
import threading
import time

import can
import pytest
from test_drive_node_support import (
    NODE_ID,
    Harness,
    RigidInertia,
    assert_channel_closed,
    frame,
    served,
    unique_channel,
)

from drive_emulator.node import DriveNode
from protocols.cia402 import PowerState
from protocols.codec import NmtState


@pytest.fixture
def harness() -> Harness:
    return Harness()


def test_random_frames_on_every_id_never_raise(harness: Harness) -> None:
    harness.start()
    rng = random.Random(301)
    for _ in range(20000):
        can_id = rng.randrange(0x800)
        if can_id == 0x000 and rng.random() < 0.9:
            continue  # keep NMT resets rare so the node stays operational most of the time
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        out = harness.node.handle(frame(can_id, data, remote=rng.random() < 0.02))
        for msg in out:
            assert not msg.is_extended_id and len(msg.data) <= 8
        if rng.random() < 0.01:
            harness.tick(rng.random() * 0.01)
    # still a working CANopen node afterwards
    harness.send(0x000, [0x81, NODE_ID])
    assert harness.sdo(0x40, 0x00, 0x10, 0x00) == [(0x585, "43 00 10 00 92 01 02 00")]


def test_extended_error_and_foreign_frames_are_ignored(harness: Harness) -> None:
    harness.start()
    extended = can.Message(arbitration_id=0x605, data=bytes(8), is_extended_id=True)
    error = can.Message(arbitration_id=0x605, data=bytes(8), is_error_frame=True)
    assert harness.node.handle(extended) == []
    assert harness.node.handle(error) == []
    for can_id in (0x186, 0x206, 0x586, 0x606, 0x706, 0x086, 0x7E5, 0x100):
        assert harness.send(can_id, bytes(8)) == []
    assert harness.send(0x705, [0x05]) == []  # someone else's heartbeat on our id
    assert harness.node.handle(frame(0x705, remote=True)) == []  # node guarding unsupported
    assert harness.node.power_state is PowerState.SWITCH_ON_DISABLED


def test_flood_handled_quickly_in_pure_calls(harness: Harness) -> None:
    harness.start()
    junk = frame(0x123, bytes(8))
    start = time.process_time()  # this process's CPU time: a loaded host's steal is not in it
    for _ in range(20000):
        harness.node.handle(junk)
    assert time.process_time() - start < 2.0
    assert len(harness.sync()) == 2


def test_served_node_keeps_answering_under_a_flood() -> None:
    channel = unique_channel("flood")
    node = DriveNode(NODE_ID, RigidInertia(), sync_loss_cycles=0)
    with (
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as master,
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as flooder,
        served(node, channel),
    ):

        def flood() -> None:  # 25000 junk frames in bursts, bounded so the test is too
            junk = can.Message(arbitration_id=0x7F0, data=bytes(8), is_extended_id=False)
            for _ in range(50):
                for _ in range(500):
                    flooder.send(junk)
                time.sleep(0.001)

        flood_thread = threading.Thread(target=flood, name="flooder")
        try:
            assert _wait_for(master, 0x700 + NODE_ID, 2.0) == b"\x00"
            master.send(frame(0x000, [0x01, NODE_ID]))
            flood_thread.start()
            answered = 0
            for _ in range(20):
                master.send(frame(0x080))
                if _wait_for(master, 0x180 + NODE_ID, 5.0) is not None:
                    answered += 1
            assert answered == 20
            master.send(frame(0x605, [0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]))
            assert _wait_for(master, 0x585, 5.0) == bytes.fromhex("4300100092010200")
            assert node.nmt_state is NmtState.OPERATIONAL
        finally:
            if flood_thread.is_alive():
                flood_thread.join()
    assert_channel_closed(channel)


def test_the_served_node_takes_its_sync_on_the_cob_id_of_0x1005() -> None:
    """A SYNC on another COB-ID than 0x080 (0x1005 rewritten): the node answers it, and the
    receive loop runs the truth hook and prepares the coming cycle on it, not on 0x080."""
    channel = unique_channel("sync-id")
    node = DriveNode(NODE_ID, RigidInertia(), sync_loss_cycles=0)
    hooked: list[float] = []
    with (
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as master,
        served(node, channel, after_sync=lambda: hooked.append(time.monotonic())),
    ):
        assert _wait_for(master, 0x700 + NODE_ID, 2.0) == b"\x00"
        master.send(frame(0x600 + NODE_ID, [0x23, 0x05, 0x10, 0x00, 0x90, 0x00, 0x00, 0x00]))
        assert _wait_for(master, 0x580 + NODE_ID, 5.0) == bytes.fromhex("6005100000000000")
        master.send(frame(0x000, [0x01, NODE_ID]))
        for _ in range(5):
            master.send(frame(0x090))
            assert _wait_for(master, 0x180 + NODE_ID, 5.0) is not None
        master.send(frame(0x080))  # no longer this node's SYNC: no answer, no hook
        assert _wait_for(master, 0x180 + NODE_ID, 0.3) is None
    assert len(hooked) == 5


def _wait_for(bus: can.BusABC, can_id: int, timeout: float) -> bytes | None:
    deadline = time.monotonic() + timeout
    while (remaining := deadline - time.monotonic()) > 0:
        msg = bus.recv(timeout=remaining)
        if msg is not None and msg.arbitration_id == can_id:
            return bytes(msg.data)
    return None
