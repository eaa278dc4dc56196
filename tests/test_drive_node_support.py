"""Test fixtures for the drive-node tests: a rigid-inertia axis, a manual clock, frame helpers.

Imported by the other ``test_drive_node_*`` modules; its own tests check the fixture itself.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence

import can
import can.interfaces.virtual
import pytest

from drive_emulator import host
from drive_emulator.axis import AxisFeedback
from drive_emulator.node import DriveNode
from protocols.truth import AxisTruth

NODE_ID = 5
COUNTS_PER_REV = 4096
RATED_TORQUE = 2.0  # [N m]
PEAK_TORQUE = 6.0  # [N m] -> 0x6072 = 3000 per mille
INERTIA = 0.01  # [kg m^2]
POLL_INTERVAL = 0.001  # [s] the receive wait of a served node (host.serve's default)
JOIN_TIMEOUT = 5.0  # [s] for a served node's loop to end once told to

_channels = itertools.count()


def unique_channel(prefix: str = "drive-node-test") -> str:
    """A virtual-bus channel name no other test uses."""
    return f"{prefix}-{next(_channels)}"


class RigidInertia:
    """A frictionless rigid rotor implementing :class:`~drive_emulator.axis.EmulatedAxis`.

    The torque commanded acts during the next ``advance`` (semi-implicit Euler); every command
    is recorded in ``torques`` [N m] and every step in ``periods`` [s].
    """

    def __init__(
        self,
        *,
        inertia: float = INERTIA,
        counts_per_rev: int = COUNTS_PER_REV,
        rated_torque: float = RATED_TORQUE,
        max_torque: float = PEAK_TORQUE,
        angle: float = 0.0,
        velocity: float = 0.0,
    ) -> None:
        self.inertia = inertia
        self._counts_per_rev = counts_per_rev
        self._rated_torque = rated_torque
        self._max_torque = max_torque
        self.angle = angle  # [rad]
        self.velocity = velocity  # [rad/s]
        self.time = 0.0  # [s]
        self.command = 0.0  # [N m]
        self.torques: list[float] = []
        self.periods: list[float] = []

    @property
    def counts_per_rev(self) -> int:
        return self._counts_per_rev

    @property
    def lead(self) -> float:
        return 0.0102  # m/rev, reported as the feed constant 0x6092

    @property
    def rated_torque(self) -> float:
        return self._rated_torque

    @property
    def max_torque(self) -> float:
        return self._max_torque

    def command_torque(self, torque: float) -> None:
        self.command = max(-self._max_torque, min(self._max_torque, torque))
        self.torques.append(torque)

    def advance(self, period: float) -> None:
        self.periods.append(period)
        self.velocity += self.command / self.inertia * period
        self.angle += self.velocity * period
        self.time += period

    def prepare(self, period: float) -> None:
        """Nothing to prepare: the command acts from the start of the cycle."""

    def feedback(self) -> AxisFeedback:
        counts = round(self.angle * self._counts_per_rev / (2.0 * math.pi))
        return AxisFeedback(counts, self.velocity, self.command)

    def truth(self) -> AxisTruth:
        return AxisTruth(
            cycle=len(self.periods) - 1,
            t=self.time, motor_position=self.angle, motor_velocity=self.velocity,
            load_position=self.angle, load_velocity=self.velocity, friction_force=0.0,
            applied_force=0.0, commanded_torque=self.command,
        )  # fmt: skip


class ManualClock:
    """A clock the test advances by hand [s]."""

    def __init__(self, start: float = 100.0) -> None:
        self.now = start

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


def frame(can_id: int, data: Iterable[int] | bytes = b"", *, remote: bool = False) -> can.Message:
    """An 11-bit CAN frame."""
    payload = bytes(data)
    return can.Message(
        arbitration_id=can_id,
        data=payload,
        is_extended_id=False,
        is_remote_frame=remote,
        dlc=len(payload),
    )


def trace(messages: Sequence[can.Message]) -> list[tuple[int, str]]:
    """Frames as (COB-ID, hex bytes) pairs, for golden comparisons."""
    return [(m.arbitration_id, bytes(m.data).hex(" ")) for m in messages]


def sdo(*data: int) -> can.Message:
    """An SDO request to NODE_ID, padded to 8 bytes."""
    return frame(0x600 + NODE_ID, bytes(data).ljust(8, b"\x00"))


class Harness:
    """A booted DriveNode (NMT pre-operational, SWITCH ON DISABLED) on a RigidInertia with a
    manual clock, driven by pure calls (no bus); ``send`` returns the trace."""

    def __init__(self, **node_options: object) -> None:
        self.axis = RigidInertia()
        self.clock = ManualClock()
        self.node = DriveNode(NODE_ID, self.axis, clock=self.clock, **node_options)  # type: ignore[arg-type]
        self.boot = trace(self.node.boot())

    def send(self, can_id: int, data: Iterable[int] | bytes = b"") -> list[tuple[int, str]]:
        """Hand one frame to the node; return what it answers."""
        return trace(self.node.handle(frame(can_id, data)))

    def sdo(self, *data: int) -> list[tuple[int, str]]:
        """One SDO request; return the answer trace."""
        return trace(self.node.handle(sdo(*data)))

    def write(self, index: int, subindex: int, value: int, size: int) -> list[tuple[int, str]]:
        """Expedited download of an integer of ``size`` bytes (two's complement)."""
        command = 0x23 | ((4 - size) << 2)
        raw = (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little")
        return self.sdo(command, index & 0xFF, index >> 8, subindex, *raw)

    def sync(self) -> list[tuple[int, str]]:
        """One SYNC (0x080, no data)."""
        return self.send(0x080)

    def tick(self, seconds: float = 0.0) -> list[tuple[int, str]]:
        """Advance the clock and tick the node."""
        self.clock.advance(seconds)
        return trace(self.node.tick())

    def start(self) -> list[tuple[int, str]]:
        """NMT start (to operational)."""
        return self.send(0x000, [0x01, NODE_ID])

    def enable_cst(self) -> None:
        """Mode 10 by SDO, then shutdown / switch on / enable operation by SDO controlword."""
        assert self.write(0x6060, 0, 10, 1) == [(0x585, "60 60 60 00 00 00 00 00")]
        for controlword in (0x06, 0x07, 0x0F):
            assert self.write(0x6040, 0, controlword, 2)[0][1].startswith("60 40 60 00")


def assert_channel_closed(channel: str) -> None:
    """No bus is left open on a virtual channel (python-can forgets a channel with no bus)."""
    assert channel not in can.interfaces.virtual.channels, f"virtual channel {channel} left open"


@contextlib.contextmanager
def served(
    node: DriveNode,
    channel: str,
    *,
    poll_interval: float = POLL_INTERVAL,
    after_sync: Callable[[], None] | None = None,
) -> Iterator[DriveNode]:
    """``node`` served by :func:`drive_emulator.host.serve` (the drive process's receive loop)
    in a thread, on its own bus on the virtual ``channel``; stopped and closed on exit."""
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    stop = threading.Event()
    runner = threading.Thread(
        target=host.serve,
        args=(bus, [node], stop),
        kwargs={"poll_interval": poll_interval, "after_sync": after_sync},
        name="drive-host",
    )
    runner.start()
    try:
        yield node
    finally:
        stop.set()
        runner.join(timeout=JOIN_TIMEOUT)
        bus.shutdown()
    assert not runner.is_alive(), "the drive's receive loop did not end"


def test_rigid_inertia_integrates_torque() -> None:
    axis = RigidInertia()
    axis.command_torque(1.0)
    axis.advance(0.001)
    assert axis.velocity == pytest.approx(0.1)
    assert axis.angle == pytest.approx(1e-4)
    assert axis.feedback() == AxisFeedback(0, pytest.approx(0.1), 1.0)  # type: ignore[arg-type]
    assert axis.torques == [1.0]
    assert axis.periods == [0.001]


def test_rigid_inertia_saturates_at_peak_torque() -> None:
    axis = RigidInertia()
    axis.command_torque(100.0)
    assert axis.command == PEAK_TORQUE
    assert axis.torques == [100.0]


class PlantHarness:
    """A DriveNode on a preset's real axis (plant, friction, tacho, encoder) with a manual clock,
    NMT operational, mode 10, 0x1006 the preset's period, OPERATION ENABLED by RPDO1; each
    :meth:`cycle` is one RPDO1 (optional) and one SYNC, the clock advanced by the period."""

    def __init__(self, preset: str = "hapticmaster-z", seed: int = 3, **node_options: object):
        from drive_emulator.plant import LeadScrewAxis
        from drive_emulator.presets import load_preset

        params = next(iter(load_preset(preset).axes.values()))
        self.axis = LeadScrewAxis(params, seed=seed)
        self.period = 1.0 / params.cycle_rate
        self.clock = ManualClock()
        self.node = DriveNode(NODE_ID, self.axis, clock=self.clock, **node_options)  # type: ignore[arg-type]
        self.node.boot()
        self.write(0x1006, 0, round(self.period * 1e6), 4)
        self.write(0x6060, 0, 10, 1)
        self.node.handle(frame(0x000, [0x01, NODE_ID]))
        for controlword in (0x06, 0x07, 0x0F):
            self.cycle(controlword, 0)

    def write(self, index: int, subindex: int, value: int, size: int) -> list[tuple[int, str]]:
        """Expedited SDO download; returns the answer trace."""
        command = 0x23 | ((4 - size) << 2)
        raw = (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little")
        return trace(self.node.handle(sdo(command, index & 0xFF, index >> 8, subindex, *raw)))

    def cycle(self, controlword: int | None = 0x0F, torque: int = 0) -> list[tuple[int, str]]:
        """RPDO1 (unless ``controlword`` is None: the master is silent), then SYNC, then the
        period passes (with a tick); returns every frame the drive sent."""
        out = []
        if controlword is not None:
            data = controlword.to_bytes(2, "little") + torque.to_bytes(2, "little", signed=True)
            out += self.node.handle(frame(0x200 + NODE_ID, data))
        out += self.node.handle(frame(0x080))
        self.clock.advance(self.period)
        out += self.node.tick()
        return trace(out)

    def position(self) -> float:
        """Motor position, linear equivalent at the nut [m] (what the encoder measures)."""
        return self.axis.truth().motor_position

    def velocity(self) -> float:
        """Load velocity [m/s]."""
        return self.axis.truth().load_velocity

    def to_nut(self, radians: float) -> float:
        """A motor angle [rad] (or rate) as a length at the nut [m] (or its rate)."""
        return radians * self.axis.lead / (2.0 * math.pi)

    def counts(self, position: float) -> int:
        """A position at the nut [m] as the drive's counts."""
        return self.node.scaling.angle_to_counts(position * 2.0 * math.pi / self.axis.lead)
