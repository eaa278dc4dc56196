"""The bus options every command that touches a bus shares (python-can's names)."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from hil.bus import BusConfig
from kernel.errors import ConfigError

R = TypeVar("R")


def bus_options(func: Callable[..., R]) -> Callable[..., R]:
    """Add python-can bus options to a click command and pass it one resolved ``bus_config``.

    Options: ``--interface/-i``, ``--channel/-c``, ``--bitrate/-b`` (bit/s), ``--port`` (UDP
    port of the UDP buses), ``--can-config FILE`` (python-can config file). Unset options
    are filled by :meth:`BusConfig.resolve`; a bad combination is a click usage error.
    """

    @click.option(
        "--interface", "-i", default=None, help="python-can interface [default: udp_loopback]"
    )
    @click.option(
        "--channel", "-c", default=None, help="channel; for the UDP buses the multicast group"
    )
    @click.option(
        "--bitrate", "-b", type=click.IntRange(min=1), default=None, help="bit rate, bit/s"
    )
    @click.option(
        "--port", type=click.IntRange(1, 65535), default=None, help="UDP port of the UDP buses"
    )
    @click.option(
        "--can-config",
        type=click.Path(exists=True, dir_okay=False, path_type=Path),
        default=None,
        help="python-can config file (instead of ~/.canrc and friends)",
    )
    @functools.wraps(func)
    def wrapper(
        *args: Any,
        interface: str | None,
        channel: str | None,
        bitrate: int | None,
        port: int | None,
        can_config: Path | None,
        **kwargs: Any,
    ) -> R:
        try:
            config = BusConfig.resolve(
                interface, channel, bitrate, port=port, config_file=can_config
            )
        except ConfigError as err:
            raise click.UsageError(str(err)) from err
        return func(*args, bus_config=config, **kwargs)

    return wrapper
