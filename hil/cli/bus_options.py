"""The bus options every command that touches a bus shares (python-can's names), resolved when
the command needs the bus, so that a command can check its other input first."""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click
from click.core import ParameterSource

from kernel.errors import ConfigError

if TYPE_CHECKING:
    from hil.bus import BusConfig

__all__ = ["BusOptions", "bus_options"]

R = TypeVar("R")


@dataclass(frozen=True)
class BusOptions:
    """The bus options as given (None: not given) and whether any of interface, channel and
    port was given on the command line."""

    interface: str | None
    channel: str | None
    bitrate: int | None
    port: int | None
    can_config: Path | None
    explicit: bool

    def resolve(self) -> BusConfig:
        """The bus: unset options filled from python-can's sources, then the bench defaults
        (:meth:`hil.bus.BusConfig.resolve`).

        :raises click.UsageError: for a bad combination, in one line.
        """
        from hil.bus import BusConfig  # python-can: loaded when a bus is needed

        try:
            return BusConfig.resolve(
                self.interface, self.channel, self.bitrate, port=self.port,
                config_file=self.can_config,
            )  # fmt: skip
        except ConfigError as err:
            raise click.UsageError(str(err)) from err


def bus_options(func: Callable[..., R]) -> Callable[..., R]:
    """Add python-can bus options to a click command and pass it one :class:`BusOptions` as
    ``bus``: ``--interface/-i``, ``--channel/-c``, ``--bitrate/-b`` (bit/s), ``--port`` (UDP
    port of the UDP buses), ``--can-config FILE`` (python-can config file)."""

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
        ctx = click.get_current_context()
        explicit = any(
            ctx.get_parameter_source(name) is ParameterSource.COMMANDLINE
            for name in ("interface", "channel", "port")
        )
        options = BusOptions(interface, channel, bitrate, port, can_config, explicit)
        return func(*args, bus=options, **kwargs)

    return wrapper
