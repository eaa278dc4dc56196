"""Entry point of the ``hil`` command.

Each subcommand's module is imported when that subcommand runs: ``hil drive`` (the emulated
drive's process, started by every trial) then loads the drive and the bus, not the controllers,
``scipy.signal``, the trial runner and the analysis, and starts in a fraction of the time.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence
from typing import Any

import click

from hil import __version__

COMMANDS: dict[str, tuple[str, str]] = {
    "analyze": ("hil.cli.analyze_cmd", "analyze_command"),
    "check": ("hil.cli.check_cmd", "check_command"),
    "compare": ("hil.cli.compare_cmd", "compare_command"),
    "drive": ("hil.cli.drive_cmd", "drive_command"),
    "identify": ("hil.cli.identify_cmd", "identify_command"),
    "plot": ("hil.cli.plot_cmd", "plot_command"),
    "export": ("hil.cli.export_cmd", "export_command"),
    "presets": ("hil.cli.presets_cmd", "presets_command"),
    "report": ("hil.cli.report_cmd", "report_command"),
    "reproduce": ("hil.cli.reproduce_cmd", "reproduce_command"),
    "run": ("hil.cli.run_cmd", "run_command"),
    "scan": ("hil.cli.scan_cmd", "scan_command"),
    "sweep": ("hil.cli.sweep_cmd", "sweep_command"),
}
"""Subcommand name -> (module, click command in it)."""


class _LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use, and whose usage errors are
    one line (``Error: Invalid value for '--plant': ...``, with where to find help) instead
    of click's usage block."""

    def main(  # type: ignore[override]
        self, args: Sequence[str] | None = None, prog_name: str | None = None, **extra: Any
    ) -> Any:
        if extra.pop("standalone_mode", True) is False:
            return super().main(args, prog_name, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, standalone_mode=False, **extra)
        except click.UsageError as err:
            where = f" (see '{err.ctx.command_path} --help')" if err.ctx is not None else ""
            click.echo(f"Error: {err.format_message()}{where}", err=True)
            sys.exit(err.exit_code)
        except click.ClickException as err:
            err.show()
            sys.exit(err.exit_code)
        except click.Abort as err:  # 130: Ctrl-C before a command took the signal over
            click.echo("Aborted!", err=True)
            sys.exit(130 if isinstance(err.__cause__, KeyboardInterrupt) else 1)
        sys.exit(code if isinstance(code, int) else 0)

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*COMMANDS, *self.commands})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        where = COMMANDS.get(cmd_name)
        if where is None:
            return super().get_command(ctx, cmd_name)  # one added with add_command
        module, name = where
        command = getattr(importlib.import_module(module), name)
        assert isinstance(command, click.Command)
        return command


@click.group(cls=_LazyGroup)
@click.version_option(__version__, prog_name="hil")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def cli(debug: bool) -> None:
    """Friction-compensation bench: emulated or real CiA 402 drives over CAN."""
