"""What every command shares: one-line errors, ``--debug`` for the traceback."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import click

from kernel.errors import BenchError

F = TypeVar("F", bound=Callable[..., Any])

OVERWRITE_FLAGS = ("force", "overwrite")
"""The names of the flags with which a command replaces its outputs."""


def friendly_errors(func: F) -> F:
    """Turn bench errors into a one-line message and exit status 1 (traceback with --debug)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        ctx = click.get_current_context()
        debug = bool(ctx.find_root().params.get("debug"))
        try:
            return func(*args, **kwargs)
        except BenchError as err:
            if debug:
                raise
            message = str(err)
            if isinstance(err, FileExistsError):
                message += overwrite_hint(ctx.command)
            raise click.ClickException(message) from err

    return wrapper  # type: ignore[return-value]


def overwrite_hint(command: click.Command) -> str:
    """How ``command`` is told to replace an output that exists ("; use --force to overwrite
    it"): its flag named ``force`` or ``overwrite``; empty for a command without one."""
    for param in command.params:
        if isinstance(param, click.Option) and param.is_flag and param.name in OVERWRITE_FLAGS:
            return f"; use {param.opts[0]} to overwrite it"
    return ""
