"""``hil drive``: run an emulated drive as its own process until Ctrl-C or SIGTERM."""

from __future__ import annotations

import ctypes
import gc
import os
import signal
import sys
from pathlib import Path
from types import FrameType

import click

from drive_emulator import host
from drive_emulator.overrides import PlantOverrides
from drive_emulator.truth_stream import TruthSender
from hil.bus import BusConfig
from hil.cli.bus_options import BusOptions, bus_options
from hil.cli.common import friendly_errors
from hil.cli.trial_options import PresetName
from hil.stop import StopFlag

READY = "ready"
PR_SET_PDEATHSIG = 1  # prctl(2) option: a signal when the parent process dies


def _stop_with_parent(parent_pid: int) -> None:
    """SIGTERM to this process when its parent dies, even by SIGKILL (Linux; elsewhere
    nothing); exit at once if the parent is already gone."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent_pid:
        raise SystemExit("the process that started this drive is gone")


def _eds_name(eds: Path | None) -> str:
    """The EDS a master reads the emulated drive with, as the repository names it."""
    return "protocols/drive.eds" if eds is None else str(eds)


@click.command("drive")
@click.option(
    "--plant", type=PresetName(), default="hapticmaster-z", show_default=True,
    help="plant preset or .toml",
)  # fmt: skip
@click.option(
    "--node-id", type=click.IntRange(1, 127), default=1, show_default=True,
    help="node id of the first axis (the next axes count up)",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True, help="seed of every plant flaw")
@click.option(
    "--truth-socket", default=None, metavar="PATH",
    help="stream each cycle's ground truth to this Unix socket (the trial runner's)",
)  # fmt: skip
@click.option(
    "--spin-window", type=click.FloatRange(min=0.0), default=None, metavar="SECONDS",
    help="udp_loopback: poll for this long after a frame instead of sleeping [default 0.002]",
)  # fmt: skip
@click.option(
    "--plant-overrides", default=None, metavar="JSON",
    help='change the plant: e.g. \'{"friction.coulomb_scale": 1.1}\' (keys as in a trial\'s '
    "[plant_overrides] table)",
)  # fmt: skip
@click.option(
    "--resolved-bus", default=None, hidden=True, metavar="JSON",
    help="the whole bus configuration as the trial runner resolved it (BusConfig.to_json); "
    "the bus options are then not used",
)  # fmt: skip
@click.option(
    "--parent-pid", type=int, default=None, hidden=True,
    help="stop when this process (the trial runner that started the drive) dies",
)  # fmt: skip
@bus_options
@friendly_errors
def drive_command(
    plant: str,
    node_id: int,
    seed: int,
    truth_socket: str | None,
    plant_overrides: str | None,
    spin_window: float | None,
    resolved_bus: str | None,
    parent_pid: int | None,
    bus: BusOptions,
) -> None:
    """Run the emulated CiA 402 drive(s) of a plant preset on a CAN bus, so that any CANopen
    master can drive them: one node per axis, cyclic synchronous torque, SYNC-paced."""
    if parent_pid is not None:
        _stop_with_parent(parent_pid)
    if resolved_bus is not None:
        bus_config = BusConfig.from_json(resolved_bus, "--resolved-bus")
    else:
        bus_config = bus.resolve()
    if spin_window is not None:
        bus_config = bus_config.with_extra(spin_window=spin_window)
    overrides = PlantOverrides.from_json(plant_overrides) if plant_overrides is not None else None
    preset, axes = host.load(plant, node_id, seed, overrides)
    if node_id + len(axes) - 1 > 127:
        raise click.BadParameter(f"{len(axes)} axes do not fit from node id {node_id}")
    stop = StopFlag()  # set by a signal handler: no lock (see hil.stop)

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with _with_arrival_stamps(bus_config).open() as can_bus:
            nodes = host.make_nodes(axes, preset.drive_eds)
            click.echo(f"emulated {preset.name} on {bus_config.describe()}")
            for line in host.describe(preset.name, axes):
                click.echo(f"  {line}")
            if overrides:
                click.echo(f"  plant overrides: {overrides.to_json()}")
            if bus_config.extra:
                options = " ".join(f"{k}={v!r}" for k, v in sorted(bus_config.extra.items()))
                click.echo(f"  bus keyword arguments: {options}")
            click.echo(
                "  reach it with python-can: "
                f"interface={bus_config.interface} channel={bus_config.channel}"
                + (f" port={bus_config.port}" if bus_config.port is not None else "")
                + f"; EDS: {_eds_name(preset.drive_eds)}; Ctrl-C stops"
            )
            sender = TruthSender(truth_socket) if truth_socket else None
            hook = host.truth_hook(sender, axes) if sender is not None else None
            click.echo(READY)
            # what exists now (imports, presets, the nodes) lives as long as this process: a
            # full collection need not walk it again (each would stall the drive for as long)
            gc.freeze()
            try:
                host.serve(can_bus, nodes, stop, after_sync=hook)
            finally:
                if sender is not None:
                    sender.close()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    click.echo("stopped")


def _with_arrival_stamps(config: BusConfig) -> BusConfig:
    """The drive's own bus: on udp_loopback its frames carry their arrival times, which the
    drive's watchdogs count from (python-can's udp_multicast and socketcan stamp arrivals
    themselves)."""
    if config.interface == "udp_loopback":
        return config.with_extra(arrival_stamps=True)
    return config
