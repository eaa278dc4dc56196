"""The hil command loads a subcommand's module only when that subcommand runs."""

from __future__ import annotations

import subprocess
import sys

from click.testing import CliRunner

from hil.cli.main import COMMANDS, cli


def test_help_lists_every_subcommand() -> None:
    result = CliRunner().invoke(cli, ["--help"])
    assert result.exit_code == 0
    for name in COMMANDS:
        assert f"  {name} " in result.output


def test_the_drive_command_does_not_load_the_controller_side() -> None:
    """The emulated drive's process starts with the drive and the bus only (no controllers,
    no analysis, no trial runner): it starts at every trial."""
    probe = (
        "import sys; from hil.cli.main import cli; import click; "
        "cli.get_command(click.Context(cli), 'drive'); "
        "print(sorted(m for m in sys.modules if m.startswith(('hil.control', 'hil.analysis', "
        "'hil.trial', 'hil.compensation', 'scipy.signal'))))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_an_unknown_subcommand_is_a_usage_error() -> None:
    result = CliRunner().invoke(cli, ["nonsense"])
    assert result.exit_code == 2
    assert "No such command 'nonsense'" in result.output
