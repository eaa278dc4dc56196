"""What every command shares: one-line errors, ``--debug`` for the traceback."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import click

from kernel.errors import BenchError

F = TypeVar("F", bound=Callable[..., Any])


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
            raise click.ClickException(str(err)) from err

    return wrapper  # type: ignore[return-value]
