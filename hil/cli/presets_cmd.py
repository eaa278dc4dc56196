"""``hil presets``: the plants, trials and sweeps shipped with the bench, and the kinds of
controller, reference and compensator a trial can name, with their parameters."""

from __future__ import annotations

import textwrap

import click

from drive_emulator.presets import load_preset, preset_names
from hil.cli.common import friendly_errors
from hil.kinds import COMPENSATORS, CONTROLLERS, REFERENCES, KindInfo
from hil.trial.spec import load_trial, trial_names


@click.command("presets")
@friendly_errors
def presets_command() -> None:
    """List the plant presets, the trials and the sweeps shipped with the bench, and the
    controller, reference and compensator kinds with their parameters (required; optional
    with their defaults), and where the Foxglove layout for recordings is."""
    click.echo("plants:")
    for name in preset_names():
        preset = load_preset(name)
        axes = ", ".join(preset.axes)
        click.echo(
            f"  {name:22s} {preset.cycle_rate:6.0f} Hz  axes: {axes:6s} {preset.description}"
        )
    click.echo("trials:")
    for name in trial_names():
        trial = load_trial(name)
        click.echo(f"  {name:22s} {trial.plant:16s} {trial.description}")
    from hil.sweep.spec import load_sweep, sweep_names

    click.echo("sweeps:")
    for name in sweep_names():
        sweep = load_sweep(name)
        click.echo(f"  {name:22s} {sweep.size():5d} points  {sweep.description}")
    from hil.recording.live import FOXGLOVE_LAYOUT

    click.echo(f"foxglove layout: {FOXGLOVE_LAYOUT}")
    for title, kinds in (
        ("controller kinds", CONTROLLERS),
        ("reference kinds", REFERENCES),
        ("compensator kinds", COMPENSATORS),
    ):
        click.echo(f"{title}:")
        for kind in kinds:
            _kind(kind)


def _kind(kind: KindInfo) -> None:
    """``  name  summary`` and the keys wrapped below it."""
    click.echo(f"  {kind.name:22s} {kind.summary}")
    for line in textwrap.wrap(kind.keys, width=70):
        click.echo(f"  {'':22s}   {line}")
