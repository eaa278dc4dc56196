"""``python -m hil``: the same as the ``hil`` command (and named so in its messages)."""

from hil.cli.main import cli

cli(prog_name="hil")
