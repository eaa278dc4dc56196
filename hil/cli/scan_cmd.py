"""``hil scan``: the CANopen nodes on a bus (:mod:`hil.commission.scan`), read only."""

from __future__ import annotations

import json

import click

from hil.cli.bus_options import BusOptions, bus_options
from hil.cli.common import friendly_errors


@click.command("scan")
@click.option(
    "--listen", type=click.FloatRange(min=0.0), default=0.3, show_default=True,
    metavar="SECONDS", help="how long to listen for boot-ups and heartbeats first",
)  # fmt: skip
@click.option(
    "--timeout", type=click.FloatRange(min=0.001), default=0.1, show_default=True,
    metavar="SECONDS", help="how long the SDO probe of node ids 1..127 waits for answers",
)  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="one JSON object per node, SI and raw")
@bus_options
@friendly_errors
def scan_command(listen: float, timeout: float, as_json: bool, bus: BusOptions) -> None:
    """List the CANopen nodes on the bus: identity 0x1018, device name 0x1008, device type
    0x1000, supported modes 0x6502, rated torque 0x6076, encoder 0x608F and feed constant 0x6092
    when present, NMT and power state. Reads only: no node changes state. Exit status 1 when no
    node answers."""
    from hil.commission.scan import describe, scan_bus

    config = bus.resolve()
    reports = scan_bus(config, listen=listen, timeout=timeout)
    if as_json:
        click.echo(json.dumps([r.to_json() for r in reports], indent=2))
    else:
        click.echo(f"{len(reports)} node(s) on {config.describe()}")
        for report in reports:
            for line in describe(report):
                click.echo(line)
    if not reports:
        raise click.ClickException(f"no CANopen node answered on {config.describe()}")
