"""Run emulated drives on a bus until told to stop: the emulated drive's process.

Several nodes may share one bus (the XY stage is two nodes): one receive loop hands every frame
to every node and sends their answers. It is the only place where a drive node meets a bus (the
nodes themselves do no I/O); the drive process and the tests use it alike. Nothing here knows
about the controller side.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import can

from drive_emulator.node import DriveNode
from drive_emulator.overrides import PlantOverrides
from drive_emulator.plant import LeadScrewAxis
from drive_emulator.presets import PlantPreset, load_preset
from drive_emulator.truth_stream import TruthSender

logger = logging.getLogger(__name__)

MAX_BACKLOG = 256
"""Frames handled before a tick at most (see :func:`serve`)."""
MAX_AGE = 2.0
"""Longest wait [s] a frame's timestamp is believed (see :func:`frame_age`)."""


class StopSignal(Protocol):
    """What :func:`serve` polls to end (``threading.Event``, ``multiprocessing.Event``)."""

    def is_set(self) -> bool:
        """True once the loop shall end."""
        ...


@dataclass(frozen=True)
class HostedAxis:
    """One emulated drive: its node id and the preset axis it runs."""

    node_id: int
    axis_name: str
    axis: LeadScrewAxis


def build_axes(preset: PlantPreset, first_node_id: int, seed: int) -> list[HostedAxis]:
    """One drive per preset axis, node ids counting up from ``first_node_id``; each axis gets
    its own seed (seed + its position) so that the axes' flaws differ but repeat."""
    return [
        HostedAxis(first_node_id + i, name, LeadScrewAxis(params, seed=seed + i))
        for i, (name, params) in enumerate(preset.axes.items())
    ]


def _send(bus: can.BusABC, messages: list[can.Message]) -> None:
    for msg in messages:
        try:
            bus.send(msg)
        except can.CanError as err:
            logger.warning("could not send 0x%03X: %s", msg.arbitration_id, err)


def _handle(
    bus: can.BusABC,
    nodes: Sequence[DriveNode],
    msg: can.Message,
    after_sync: Callable[[], None] | None,
) -> None:
    """Every node handles ``msg`` (with the time it has waited since it arrived, up to its own
    turn) and its answers go out; after a SYNC, once every node's answer is out, each node is
    told so (its RPDO deadlines allow for that), then the truth hook, then each node prepares
    its coming cycle (off the SYNC-to-feedback path)."""
    for node in nodes:
        _send(bus, node.handle(msg, frame_age(msg)))
    synced = [node for node in nodes if node.is_sync(msg)]  # each node's own SYNC (0x1005)
    if synced:
        for node in synced:
            node.sync_answered()
        if after_sync is not None:
            after_sync()
        for node in synced:
            node.prepare_cycle()


def frame_age(msg: can.Message, now: float | None = None) -> float:
    """How long [s] ``msg`` has waited since it arrived: now (``time.time()``) minus its
    timestamp (the interface's arrival time, epoch seconds); 0 for a frame without one, and
    for an age outside [0, :data:`MAX_AGE`] (an interface whose stamps count from elsewhere,
    or a clock step: not believed)."""
    if msg.timestamp <= 0.0:
        return 0.0
    age = (time.time() if now is None else now) - msg.timestamp
    return age if 0.0 <= age <= MAX_AGE else 0.0


def serve(
    bus: can.BusABC,
    nodes: Sequence[DriveNode],
    stop: StopSignal,
    *,
    poll_interval: float = 0.001,
    after_sync: Callable[[], None] | None = None,
) -> None:
    """Boot the nodes, then receive, handle and tick until ``stop`` is set.

    The receive wait is bounded by ``poll_interval`` [s] and the nodes tick (watchdogs,
    heartbeats, SDO timeouts) whenever ``poll_interval`` has passed since their last tick, also
    under a flood of frames, which therefore cannot starve them: after at most
    :data:`MAX_BACKLOG` queued frames, the watchdogs judging as of the last one's arrival.
    ``after_sync`` is called once every node has handled a SYNC (the truth stream's hook).
    """
    for node in nodes:
        _send(bus, node.boot())
    next_tick = time.monotonic()
    while not stop.is_set():
        msg = bus.recv(timeout=poll_interval)
        if msg is not None:
            _handle(bus, nodes, msg, after_sync)
        now = time.monotonic()
        if msg is None or now >= next_tick:
            # Frames that queued up while this process was not scheduled (an emulator can be
            # descheduled, a real drive cannot) are handled before the watchdog looks at the
            # time since the last SYNC; the bound keeps a flood from starving the tick, which
            # then judges as of the last frame handled (those after it are still unread).
            last: can.Message | None = None
            for _ in range(MAX_BACKLOG):
                pending = bus.recv(timeout=0.0)
                if pending is None:
                    last = None
                    break
                _handle(bus, nodes, pending, after_sync)
                last = pending
            next_tick = time.monotonic() + poll_interval
            for node in nodes:
                _send(bus, node.tick(0.0 if last is None else frame_age(last)))


def make_nodes(axes: Sequence[HostedAxis], eds: Path | None = None) -> list[DriveNode]:
    """One drive node per hosted axis (to :func:`serve` on a bus), each with the dictionary of
    ``eds`` (the preset's ``drive_eds``; None: the shipped EDS)."""
    return [DriveNode(a.node_id, a.axis, eds=eds) for a in axes]


def describe(preset_name: str, axes: Sequence[HostedAxis]) -> list[str]:
    """One line per hosted drive, for the operator."""
    return [
        f"node {a.node_id}: {preset_name} axis {a.axis_name} "
        f"({a.axis.counts_per_rev} counts/rev, rated {a.axis.rated_torque:g} N m, "
        f"lead {a.axis.lead * 1000:g} mm, {a.axis.params.cycle_rate:g} Hz)"
        for a in axes
    ]


def load(
    preset_name: str, first_node_id: int, seed: int, overrides: PlantOverrides | None = None
) -> tuple[PlantPreset, list[HostedAxis]]:
    """The preset (with ``overrides`` on every axis) and its drives (:func:`build_axes`)."""
    preset = load_preset(preset_name, overrides)
    return preset, build_axes(preset, first_node_id, seed)


def truth_hook(sender: TruthSender, axes: Sequence[HostedAxis]) -> Callable[[], None]:
    """After each SYNC: one ground-truth record per axis whose plant advanced."""
    last = {a.node_id: a.axis.truth().t for a in axes}

    def hook() -> None:
        for a in axes:
            state = a.axis.truth()
            if state.t != last[a.node_id]:
                last[a.node_id] = state.t
                sender.send(a.node_id, state)

    return hook
