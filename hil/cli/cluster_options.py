"""The options of the commands that run trials as Dask tasks (``hil sweep``, ``hil
reproduce``): the engine and the cluster."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import click

F = TypeVar("F", bound=Callable[..., Any])


def engine_option(default: str) -> Callable[[F], F]:
    """``--engine lockstep|direct`` with ``default``."""
    return click.option(
        "--engine", type=click.Choice(["lockstep", "direct"]), default=default,
        show_default=True,
        help="lockstep: each trial over CAN with its own emulated drive process; direct: "
        "stepped in its worker without a bus (the same results, faster)",
    )  # fmt: skip


def scheduler_option(func: F) -> F:
    """``--scheduler ADDRESS``: an existing Dask cluster instead of a local one."""
    return click.option(
        "--scheduler", default=None, metavar="ADDRESS",
        help="an existing Dask cluster's scheduler (tcp://host:8786) instead of a local one",
    )(func)  # fmt: skip
