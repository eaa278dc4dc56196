"""Test helpers that start real things: an emulated drive in a thread on a virtual bus, an
emulated drive as its own process (``python -m hil drive``), and a small lockstep PD trial."""

from __future__ import annotations

import math
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import can

from drive_emulator import host
from drive_emulator.node import DriveNode
from hil.bus import BusConfig
from hil.link.base import Feedback
from hil.link.cia402 import CiA402Link
from hil.link.cyclic import CycleRecord, CycleStats, CyclicMaster, Mode, stop_drives
from hil.link.pdo_plan import STANDARD, PdoPlan
from hil.link.port import FramePort
from hil.trial.emulator import EmulatedDriveProcess


@contextmanager
def drive_thread(
    preset: str = "hapticmaster-z", *, seed: int = 0, node_id: int = 1
) -> Iterator[tuple[str, list[DriveNode]]]:
    """Emulated drive(s) of ``preset`` serving a fresh virtual channel in a thread; yields the
    channel name and the nodes."""
    channel = f"test-{uuid.uuid4().hex[:8]}"
    bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    _, axes = host.load(preset, node_id, seed)
    nodes = host.make_nodes(axes)
    stop = threading.Event()
    thread = threading.Thread(target=host.serve, args=(bus, nodes, stop), name="drive-host")
    thread.start()
    try:
        yield channel, nodes
    finally:
        stop.set()
        thread.join(timeout=5.0)
        bus.shutdown()


@contextmanager
def drive_process(
    config: BusConfig, preset: str = "hapticmaster-z", *, seed: int = 0, node_id: int = 1
) -> Iterator[EmulatedDriveProcess]:
    """``python -m hil drive`` on ``config``'s bus as a child process, ready when yielded."""
    with EmulatedDriveProcess(config, preset, seed=seed, node_id=node_id) as drive:
        yield drive


@dataclass(frozen=True)
class Sample:
    """One cycle of the test trial: feedback position [m] and velocity [m/s], force sent [N],
    the torque actual the drive reported as a force [N] (standard PDOs); and when its SYNC
    went out [s since the first] and its slack [s] (real time), which two equal trials need
    not share."""

    position: float
    velocity: float
    force: float
    applied: float = math.nan
    sync_time: float = field(default=math.nan, compare=False)
    slack: float = field(default=math.nan, compare=False)


def pd_trial(
    bus: can.BusABC,
    cycles: int,
    *,
    node_id: int = 1,
    rate: float = 2500.0,
    mode: Mode = Mode.LOCKSTEP,
    plan: PdoPlan = STANDARD,
    amplitude: float = 0.005,
    sync_loss_cycles: int | None = None,
    max_silent_cycles: int | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> tuple[list[Sample], CycleStats, CiA402Link]:
    """A PD position loop on a 1 Hz sine of ``amplitude`` [m], HapticMaster-like gains, run
    through the CiA 402 link; returns what the controller saw and sent each cycle.
    ``sync_loss_cycles``: the drive's SYNC watchdog, default the master's for the mode;
    ``max_silent_cycles``: the master's, default its own; ``clock`` [s] the master's."""
    port = FramePort(bus, clock=clock)
    link = CiA402Link(port, node_id, plan=plan)
    link.connect()
    master = CyclicMaster(
        port, [link], period=1.0 / rate, mode=mode, max_silent_cycles=max_silent_cycles
    )
    link.sync_loss_cycles = (
        master.watchdog_cycles() if sync_loss_cycles is None else sync_loss_cycles
    )
    link.configure(1.0 / rate)
    link.enable()
    kp, kd = 2.0e4, 400.0  # N/m, N s/m at the nut
    samples: list[Sample] = []

    def controller(k: int, feedback: tuple[Feedback, ...] | list[Feedback]) -> list[float]:
        t = k / rate
        ref = amplitude * math.sin(2 * math.pi * t)
        ref_v = amplitude * 2 * math.pi * math.cos(2 * math.pi * t)
        fb = feedback[0]
        force = kp * (ref - fb.position) + kd * (ref_v - fb.velocity)
        return [force]

    def observe(record: CycleRecord) -> None:
        fb = record.feedback[0]
        samples.append(
            Sample(
                fb.position, fb.velocity, record.forces[0], fb.force, record.sync_time, record.slack
            )
        )

    try:
        stats = master.run(controller, cycles, observer=observe)
    finally:
        stop_drives([link])
    return samples, stats, link
