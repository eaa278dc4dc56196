"""Golden frame traces of the CiA 402 link's set-up, byte for byte.

:class:`~hil.link.cia402.CiA402Link` runs connect(), configure() and enable() against the
emulated drive served by :func:`drive_emulator.host.serve` in a thread, on a real python-can
virtual bus; the master's :class:`~hil.link.port.FramePort` taps every frame both ways. The
whole sequence must equal the trace in ``tests/data/link_setup_<plan>.trace``: one frame a line,
``tx`` (the master sent it) or ``rx`` (the master received it), the CAN-ID and the data bytes in
hex, then a ``#`` comment that says what the frame is in CiA 301/402 terms.

The trace is deterministic: the master's bus is open before the drive boots (so the boot-up is
its first frame), the producer heartbeat time 0x1017 is 0 in the EDS (no heartbeat), the
event timers are 0, no SYNC is sent, and the drive answers every SDO in the same step as the
frames it triggers, so the master takes them in one order whatever the threads' timing.
"""

from __future__ import annotations

import threading
import uuid
from pathlib import Path

import can
import pytest

from drive_emulator import host
from hil.link.cia402 import CiA402Link
from hil.link.pdo_plan import COMPACT, STANDARD, PdoPlan
from hil.link.port import FramePort
from protocols.od import load

DATA = Path(__file__).parent / "data"
NODE_ID = 1
PERIOD = 0.0004  # [s] 2500 Hz: 0x1006 = 400 us
LIMITS = (-0.05, 0.05)  # [m] at the nut: 0x607D = -+9804 counts (2000 counts per 10.2 mm)
SYNC_LOSS_CYCLES = 10_000
"""0x2000: 4 s of silence, so that no stall of a loaded host between the enable and the last
statusword read trips the drive's SYNC watchdog (no SYNC is sent here)."""
BOOT_TIMEOUT = 5.0  # [s] for the drive thread's boot-up
SDO_TIMEOUT = 5.0  # [s] per SDO answer: a loaded host delays the drive thread, never the bytes
JOIN_TIMEOUT = 5.0  # [s] for the drive thread to end once told to


def _line(msg: can.Message, sent: bool) -> str:
    data = " ".join(f"{b:02x}" for b in msg.data)
    return f"{'tx' if sent else 'rx'} {msg.arbitration_id:03x} {data}".rstrip()


def read_trace(path: Path) -> list[str]:
    """The frames of a trace file, comments and blank lines left out."""
    frames = []
    for raw in path.read_text(encoding="ascii").splitlines():
        line = raw.split("#", 1)[0].strip()
        if line:
            frames.append(" ".join(line.split()))
    return frames


def record_setup(plan: PdoPlan) -> list[str]:
    """Every frame of the drive's boot-up, then connect(), configure() and enable()."""
    channel = f"golden-{uuid.uuid4().hex[:8]}"
    frames: list[str] = []
    with (
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus,
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as drive_bus,
    ):
        port = FramePort(bus, tap=lambda msg, sent: frames.append(_line(msg, sent)))
        _, axes = host.load("hapticmaster-z", NODE_ID, 0)
        nodes = host.make_nodes(axes)
        stop = threading.Event()
        thread = threading.Thread(target=host.serve, args=(drive_bus, nodes, stop), name="drive")
        thread.start()
        try:
            assert port.wait_for(lambda: bool(frames), BOOT_TIMEOUT), "no boot-up"
            link = CiA402Link(
                port,
                NODE_ID,
                plan=plan,
                sdo_timeout=SDO_TIMEOUT,
                sync_loss_cycles=SYNC_LOSS_CYCLES,
            )
            link.connect()
            link.configure(PERIOD, LIMITS)
            link.enable()
        finally:
            stop.set()
            thread.join(timeout=JOIN_TIMEOUT)
        assert not thread.is_alive()
    return frames


@pytest.mark.parametrize("plan", [STANDARD, COMPACT], ids=lambda p: p.name)
def test_setup_sequence_matches_the_golden_trace(plan: PdoPlan) -> None:
    golden = read_trace(DATA / f"link_setup_{plan.name}.trace")
    assert record_setup(plan) == golden


def _frames(trace: list[str]) -> list[tuple[str, int, bytes]]:
    out = []
    for line in trace:
        direction, can_id, *data = line.split()
        out.append((direction, int(can_id, 16), bytes(int(b, 16) for b in data)))
    return out


def _size(mux: bytes) -> int | None:
    """The EDS size [bytes] of the object an SDO multiplexer (index LE, subindex) names."""
    return load(NODE_ID).entry(int.from_bytes(mux[:2], "little"), mux[2]).size


def _check_sdo(request: bytes, answer: bytes, segment: dict[str, int]) -> None:
    """One SDO request and its answer, as CiA 301 lays out the command byte (ccs/scs in bits
    7-5; expedited: n bits 3-2, e bit 1, s bit 0; segments: toggle bit 4, n bits 3-1, c bit
    0), the expedited sizes those of the objects' EDS data types. ``segment`` carries a
    segmented upload's toggle and bytes left across calls."""
    assert len(request) == len(answer) == 8
    command, reply = request[0], answer[0]
    if command >> 5 == 1:  # initiate download, expedited with the size indicated
        assert command & 0x13 == 0x03, f"0x{command:02X}"
        size = 4 - (command >> 2 & 3)
        assert size == _size(request[1:4])
        assert request[4 + size :] == bytes(4 - size)
        assert answer == bytes([0x60]) + request[1:4] + bytes(4)
    elif command >> 5 == 2:  # initiate upload
        assert request == bytes([0x40]) + request[1:4] + bytes(4)
        assert answer[1:4] == request[1:4]
        if reply == 0x41:  # segmented, size indicated
            assert _size(request[1:4]) is None  # a string
            segment.update(toggle=0, left=int.from_bytes(answer[4:], "little"))
        else:
            assert reply in (0x43, 0x47, 0x4B, 0x4F), f"0x{reply:02X}"
            size = 4 - (reply >> 2 & 3)
            assert size == _size(request[1:4])
            assert answer[4 + size :] == bytes(4 - size)
    else:  # upload segment
        assert command == 0x60 | segment["toggle"] << 4 and request[1:] == bytes(7)
        assert reply & 0xF0 == segment["toggle"] << 4
        size = 7 - (reply >> 1 & 7)
        assert answer[1 + size :] == bytes(7 - size)
        segment["left"] -= size
        assert bool(reply & 1) == (segment["left"] == 0), "last segment flag"
        segment["toggle"] ^= 1


@pytest.mark.parametrize("plan", [STANDARD, COMPACT], ids=lambda p: p.name)
def test_golden_traces_follow_cia_301(plan: PdoPlan) -> None:
    """The stored traces are right, not merely recorded: boot-up first, NMT commands to our
    node, every SDO request answered in order with the command byte CiA 301 prescribes, no
    SYNC, heartbeat, EMCY or abort."""
    frames = _frames(read_trace(DATA / f"link_setup_{plan.name}.trace"))
    assert frames[0] == ("rx", 0x700 + NODE_ID, b"\x00")
    sdo_rx, sdo_tx = 0x600 + NODE_ID, 0x580 + NODE_ID
    request: bytes | None = None
    segment: dict[str, int] = {}
    for direction, can_id, data in frames[1:]:
        if can_id == 0x000:
            assert direction == "tx" and data in (bytes([0x80, NODE_ID]), bytes([0x01, NODE_ID]))
        elif can_id == sdo_rx:
            assert direction == "tx" and request is None, "a request before the last answer"
            request = data
        elif can_id == sdo_tx:
            assert direction == "rx" and request is not None, "an answer nobody asked for"
            _check_sdo(request, data, segment)
            request = None
        else:  # the compact plan's event-driven statusword TPDO2
            assert (direction, can_id, len(data)) == ("rx", 0x280 + NODE_ID, 2), can_id
            assert plan is COMPACT
    assert request is None
    assert segment == {"toggle": 0, "left": 0}  # the name: six segments, all of it
