"""``hil check --drive FILE``: a drive against its description and the cycle timing, without
enabling it (:mod:`hil.commission.check`)."""

from __future__ import annotations

from pathlib import Path

import click

from hil.cli.bus_options import BusOptions, bus_options
from hil.cli.common import friendly_errors


@click.command("check")
@click.argument("trial", required=False, default=None)
@click.option(
    "--drive", "drive", type=click.Path(dir_okay=False, path_type=Path), required=True,
    metavar="FILE", help="the drive description (TOML: its EDS, node id, units, limits)",
)  # fmt: skip
@click.option(
    "--rate", type=click.FloatRange(min=1.0, max=100_000.0), default=None, metavar="HZ",
    help="SYNC rate of the timing check [default: the TRIAL's rate]",
)  # fmt: skip
@click.option(
    "--duration", type=click.FloatRange(min=0.0, min_open=True), default=1.0, show_default=True,
    metavar="SECONDS", help="how long SYNC runs for the timing check",
)  # fmt: skip
@bus_options
@friendly_errors
def check_command(
    trial: str | None, drive: Path, rate: float | None, duration: float, bus: BusOptions
) -> None:
    """Check the drive described by --drive FILE on the bus, as TRIAL (a shipped trial or a
    .toml; optional with --rate) would run it: identity, units, limits and PDO mapping against
    the description, then SYNC at the trial's rate for a second with the drive not enabled
    (round trip of its TPDOs). Exit status 0 only if everything holds."""
    from hil.commission.check import check_on_bus
    from hil.trial.spec import load_trial

    pdo, limits = "standard", None
    if trial is not None:
        spec = load_trial(trial)
        pdo, limits = spec.pdo, spec.position_limits
        rate = rate if rate is not None else spec.rate
    if rate is None:
        raise click.UsageError("give --rate HZ, or a TRIAL with a rate")
    config = bus.resolve()
    description, report = check_on_bus(
        config, drive, rate=rate, pdo=pdo, duration=duration, position_limits=limits
    )
    click.echo(f"checked node {description.node_id} ({description.source}) on {config.describe()}")
    for finding in report.findings:
        click.echo(f"{'ok  ' if finding.ok else 'FAIL'} {finding.text}")
    if not report.ok:
        failed = sum(not f.ok for f in report.findings)
        raise click.ClickException(f"{failed} check(s) failed; the drive was not enabled")
    click.echo("every check holds; the drive was not enabled")
