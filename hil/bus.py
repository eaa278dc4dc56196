"""Bus configuration the way python-can users expect it.

One frozen :class:`BusConfig` is built at the edge (CLI options, trial file, test) and passed
down; :meth:`BusConfig.open` is the only place that turns it into a :class:`can.BusABC`.

Unset fields are filled from python-can's own configuration sources, in python-can's order
(:func:`can.util.load_config`): explicit arguments, ``can.rc``, the environment variables
``CAN_INTERFACE`` / ``CAN_CHANNEL`` / ``CAN_BITRATE`` / ``CAN_CONFIG`` (JSON), then the config
file (``~/can.conf``, ``/etc/can.conf``, ``~/.can``, ``~/.canrc`` or the one given). If no source
names an interface, the bench default is python-can's ``udp_multicast`` interface, which links
processes on one host (the controller and the emulated drive) over a UDP multicast group.

For ``udp_multicast`` the *channel* is the multicast group address and the UDP *port* is a
separate keyword of :class:`can.interfaces.udp_multicast.UdpMulticastBus`; the port is what keeps
two trials (or two tests) apart, so :class:`BusConfig` carries it and :meth:`BusConfig.for_trial`
picks a fresh one.
"""

from __future__ import annotations

import copy
import functools
import ipaddress
import itertools
import os
import random
import secrets
import socket
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final, TypeVar

import can
import can.util
import click

from hil.udp_loopback import LoopbackUdpMulticastBus
from kernel.errors import ConfigError

__all__ = [
    "DEFAULT_BITRATE",
    "DEFAULT_INTERFACE",
    "DEFAULT_UDP_GROUP_IPV4",
    "DEFAULT_UDP_GROUP_IPV6",
    "DEFAULT_UDP_PORT",
    "DEFAULT_VIRTUAL_CHANNEL",
    "BusConfig",
    "ForwardingBus",
    "NoEchoBus",
    "bus_options",
    "default_udp_group",
    "free_udp_port",
    "socketcan_available",
]

#: Interface used when no python-can configuration source names one.
DEFAULT_INTERFACE: Final = "udp_multicast"
#: Nominal bit rate, bit/s, when no source names one (CiA 402 drives usually run 1 Mbit/s).
DEFAULT_BITRATE: Final = 1_000_000
#: python-can's default udp_multicast group (IPv6, site-local scope).
DEFAULT_UDP_GROUP_IPV6: Final = "ff15:7079:7468:6f6e:6465:6d6f:6d63:6173"
#: python-can's IPv4 fallback group (administratively scoped).
DEFAULT_UDP_GROUP_IPV4: Final = "239.74.163.2"
#: python-can's default udp_multicast port.
DEFAULT_UDP_PORT: Final = 43113
#: Channel used for ``virtual`` when none is configured (python-can's own default name).
DEFAULT_VIRTUAL_CHANNEL: Final = "channel-0"

# Ports handed out by free_udp_port(): above the well-known/common service ports and below both
# the Linux ephemeral range (32768-60999) and the IANA dynamic range (49152-65535).
_TRIAL_PORTS: Final = range(20_000, 32_768)
_port_cursor = itertools.count(random.randrange(len(_TRIAL_PORTS)))

# Keys of python-can's merged configuration that BusConfig holds in its own fields.
_OWN_KEYS: Final = frozenset({"interface", "channel", "bitrate", "port"})
# Software buses that carry no bit timing; bitrate is not passed to them.
_NO_BITRATE: Final = frozenset({"virtual", "udp_multicast"})

R = TypeVar("R")


def _one_line(err: BaseException) -> str:
    """Return ``err`` as one line: its type and its message with whitespace collapsed."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _udp_group_usable(group: str) -> bool:
    """Tell whether this host can join the multicast ``group`` (IPv4 or IPv6 literal)."""
    family = socket.AF_INET6 if ipaddress.ip_address(group).version == 6 else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_DGRAM) as sock:
            packed = socket.inet_pton(family, group)
            if family == socket.AF_INET6:
                request = packed + struct.pack("@I", 0)
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_JOIN_GROUP, request)
            else:
                request = packed + struct.pack("@I", socket.INADDR_ANY)
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, request)
    except OSError:
        return False
    return True


@functools.cache
def default_udp_group() -> str:
    """The bench's udp_multicast group: python-can's IPv4 group, joined on loopback only
    (:mod:`hil.udp_loopback`), so that bench traffic never leaves this host."""
    return DEFAULT_UDP_GROUP_IPV4


def _is_ipv4(address: str) -> bool:
    try:
        return ipaddress.ip_address(address).version == 4
    except ValueError:
        return False


def _port_free(port: int) -> bool:
    """Bind-test ``port`` on UDP for IPv4 and (where present) IPv6, without address reuse."""
    families = [(socket.AF_INET, "0.0.0.0")]
    if socket.has_ipv6:
        families.append((socket.AF_INET6, "::"))
    for family, address in families:
        try:
            sock = socket.socket(family, socket.SOCK_DGRAM)
        except OSError:
            continue  # this family is absent here: nobody can hold the port on it
        try:
            sock.bind((address, port))
        except OSError:
            return False
        finally:
            sock.close()
    return True


def free_udp_port() -> int:
    """Return a UDP port that nothing on this host is bound to right now.

    Ports come from 20000-32767, below the ephemeral ranges, in a per-process sequence that
    starts at a random offset, so that two calls in one process never return the same port
    (until the range wraps) and parallel processes rarely collide. A port is only free at the
    time of the check: open the bus soon after.
    """
    for _ in range(len(_TRIAL_PORTS)):
        port = _TRIAL_PORTS[next(_port_cursor) % len(_TRIAL_PORTS)]
        if _port_free(port):
            return port
    raise ConfigError("free_udp_port", "port", f"a free UDP port in {_TRIAL_PORTS}, found none")


def socketcan_available(channel: str = "vcan0") -> tuple[bool, str]:
    """Tell whether the socketcan ``channel`` can be opened here, and if not, why.

    Opens and binds a raw CAN socket (what python-can's socketcan interface does) and checks that
    the network interface is up. Returns ``(True, "")`` or ``(False, reason)``; the reason is one
    line, suited to ``pytest.skip``.
    """
    af_can = getattr(socket, "AF_CAN", None)
    if af_can is None:
        return False, "socketcan: this platform has no AF_CAN sockets"
    try:
        sock = socket.socket(af_can, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as err:
        return False, f"socketcan: the kernel refuses AF_CAN sockets ({_one_line(err)})"
    try:
        sock.bind((channel,))
    except OSError as err:
        return False, f"socketcan: cannot bind to {channel!r} ({_one_line(err)})"
    finally:
        sock.close()
    flags = Path("/sys/class/net") / channel / "flags"
    try:
        is_up = int(flags.read_text(encoding="ascii"), 16) & 0x1  # IFF_UP
    except (OSError, ValueError):
        return True, ""  # no sysfs here: the bind above is all we can check
    if not is_up:
        return False, f"socketcan: {channel!r} is down (ip link set {channel} up)"
    return True, ""


@dataclass(frozen=True)
class BusConfig:
    """What python-can needs to open one bus.

    :param interface: python-can interface name (``udp_multicast``, ``virtual``, ``socketcan``,
        ``pcan``, ...).
    :param channel: interface-specific channel; for ``udp_multicast`` the multicast group (an
        IPv4 address in 224.0.0.0/4 or an IPv6 address in ff00::/8).
    :param bitrate: nominal bit rate, bit/s. Passed to hardware interfaces; for the software buses
        (``virtual``, ``udp_multicast``) it is only used for bus-load accounting and by
        :class:`hil.busload.WireTimeBus`.
    :param port: UDP port for ``udp_multicast`` (defaults to python-can's 43113); passed as the
        ``port`` keyword to other interfaces that take one (e.g. ``socketcand``) when set.
    :param extra: further keyword arguments for the python-can bus (from ``CAN_CONFIG`` or the
        config file), read-only.
    """

    interface: str
    channel: str
    bitrate: int = DEFAULT_BITRATE
    port: int | None = field(default=None, kw_only=True)
    extra: Mapping[str, object] = field(default_factory=dict, kw_only=True, hash=False)

    def __post_init__(self) -> None:
        source = f"bus {self.interface}:{self.channel}"
        if self.interface not in can.VALID_INTERFACES:
            names = ", ".join(sorted(can.VALID_INTERFACES))
            raise ConfigError(source, "interface", f"one of {names}")
        if isinstance(self.bitrate, bool) or not isinstance(self.bitrate, int) or self.bitrate <= 0:
            raise ConfigError(
                source, "bitrate", f"a positive integer in bit/s, got {self.bitrate!r}"
            )
        if self.interface == "udp_multicast":
            try:
                group = ipaddress.ip_address(self.channel)
            except ValueError:
                group = None
            if group is None or not group.is_multicast:
                raise ConfigError(
                    source, "channel", "an IP multicast group (224.0.0.0/4 or ff00::/8)"
                )
            if self.port is None:
                object.__setattr__(self, "port", DEFAULT_UDP_PORT)
        port = self.port
        if port is not None and (isinstance(port, bool) or not isinstance(port, int)):
            raise ConfigError(source, "port", f"an integer UDP/TCP port, got {port!r}")
        if port is not None and not 0 < port < 65536:
            raise ConfigError(source, "port", f"a port in 1..65535, got {port}")
        clash = _OWN_KEYS.intersection(self.extra)
        if clash:
            raise ConfigError(source, "extra", f"no {sorted(clash)} (they are fields of BusConfig)")
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))

    def __reduce__(self) -> tuple[Callable[..., BusConfig], tuple[object, ...]]:
        # a mappingproxy does not pickle; configs go to the emulator process by pickle
        return _rebuild_bus_config, (
            self.interface,
            self.channel,
            self.bitrate,
            self.port,
            dict(self.extra),
        )

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def resolve(
        cls,
        interface: str | None = None,
        channel: str | None = None,
        bitrate: int | None = None,
        *,
        port: int | None = None,
        config_file: str | os.PathLike[str] | None = None,
        context: str | None = None,
    ) -> BusConfig:
        """Fill unset fields from python-can's configuration, then from the bench defaults.

        :param interface: python-can interface name; ``None`` to look it up.
        :param channel: channel; ``None`` to look it up (default for ``udp_multicast``: the
            python-can group, IPv6 where usable; for ``virtual``: ``"channel-0"``).
        :param bitrate: bit rate, bit/s; ``None`` to look it up (default 1 Mbit/s).
        :param port: UDP port for ``udp_multicast``; ``None`` to look it up (default 43113).
        :param config_file: python-can config file to read instead of the default locations.
        :param context: python-can config context: the section of the file and the suffix of the
            environment variables (``CAN_INTERFACE_<context>``, ...), as in ``can.Bus``.
        :raises ConfigError: on an unknown interface or a malformed value, with a one-line message.
        """
        path = None if config_file is None else os.fspath(config_file)
        source = path if path is not None else "python-can config"
        given: dict[str, Any] = {
            key: value
            for key, value in (
                ("interface", interface),
                ("channel", channel),
                ("bitrate", bitrate),
                ("port", port),
            )
            if value is not None
        }
        try:
            if "interface" not in given and not _some_source_names_interface(path, context):
                given["interface"] = DEFAULT_INTERFACE
            merged: dict[str, Any] = dict(
                can.util.load_config(path=path, config=given, context=context)
            )
        except can.CanInterfaceNotImplementedError as err:
            names = ", ".join(sorted(can.VALID_INTERFACES))
            raise ConfigError(source, "interface", f"one of {names} ({err})") from err
        except (ValueError, TypeError) as err:  # bad port, bad CAN_CONFIG JSON, bad state
            raise ConfigError(
                source, "config", f"valid python-can options ({_one_line(err)})"
            ) from err

        name = str(merged.pop("interface"))
        raw_channel = merged.pop("channel", None)
        if raw_channel is None:
            if name == "udp_multicast":
                raw_channel = default_udp_group()
            elif name == "virtual":
                raw_channel = DEFAULT_VIRTUAL_CHANNEL
            else:
                raise ConfigError(
                    source,
                    "channel",
                    f"a channel for interface {name!r} (--channel or CAN_CHANNEL)",
                )
        raw_bitrate = merged.pop("bitrate", DEFAULT_BITRATE)
        if isinstance(raw_bitrate, float) and raw_bitrate.is_integer():
            raw_bitrate = int(raw_bitrate)
        if not isinstance(raw_bitrate, int):
            raise ConfigError(source, "bitrate", f"an integer in bit/s, got {raw_bitrate!r}")
        raw_port = merged.pop("port", None)
        return cls(name, str(raw_channel), raw_bitrate, port=raw_port, extra=merged)

    @classmethod
    def for_trial(cls, bitrate: int = DEFAULT_BITRATE, group: str | None = None) -> BusConfig:
        """Return a ``udp_multicast`` config on a fresh port, so that trials do not hear each other.

        :param bitrate: nominal bit rate for load accounting and wire-time emulation, bit/s.
        :param group: multicast group; default python-can's (IPv6 where usable, else IPv4).
        """
        return cls("udp_multicast", group or default_udp_group(), bitrate, port=free_udp_port())

    # -- use ----------------------------------------------------------------------------------

    def bus_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``can.Bus`` (config sources are ignored: this is resolved)."""
        kwargs: dict[str, Any] = {
            "interface": self.interface,
            "channel": self.channel,
            "ignore_config": True,
        }
        if self.interface not in _NO_BITRATE:
            kwargs["bitrate"] = self.bitrate
        if self.port is not None:
            kwargs["port"] = self.port
        kwargs.update(self.extra)
        return kwargs

    def describe(self) -> str:
        """Return a short label such as ``udp_multicast:239.74.163.2:24567 @ 1000000 bit/s``."""
        port = "" if self.port is None else f":{self.port}"
        return f"{self.interface}:{self.channel}{port} @ {self.bitrate} bit/s"

    def open(self) -> can.BusABC:
        """Open the bus with ``can.Bus``; the caller shuts it down (``with cfg.open() as bus``).

        A ``udp_multicast`` bus on an IPv4 group is confined to the loopback interface and hears
        no echo of its own frames (:class:`hil.udp_loopback.LoopbackUdpMulticastBus`);
        ``extra={"loopback": False}`` gives python-can's plain bus, wrapped in
        :class:`NoEchoBus`, because a multicast socket also receives the datagrams it sent
        itself and a CAN controller does not. ``extra={"wire_time": True}`` (or
        ``wire_time = True`` in a python-can config file) makes every send take the frame's
        time on a wire at ``bitrate`` (:class:`hil.busload.WireTimeBus`).

        :raises ConfigError: if the interface cannot be loaded or the channel cannot be opened,
            with a one-line message; the python-can or OS error is chained.
        """
        source = f"bus {self.describe()}"
        kwargs = self.bus_kwargs()
        loopback = bool(kwargs.pop("loopback", True))
        wire_time = bool(kwargs.pop("wire_time", False))
        spin_window = kwargs.pop("spin_window", None)
        bus: can.BusABC
        try:
            if self.interface == "udp_multicast" and loopback and _is_ipv4(self.channel):
                kwargs.pop("interface")
                kwargs.pop("ignore_config")
                if spin_window is not None:
                    kwargs["spin_window"] = float(spin_window)
                bus = LoopbackUdpMulticastBus(**kwargs)
            else:
                bus = can.Bus(**kwargs)
        except NotImplementedError as err:  # CanInterfaceNotImplementedError is one too
            raise ConfigError(
                source, "interface", f"an interface usable here ({_one_line(err)})"
            ) from err
        except (can.CanInitializationError, OSError, ValueError, TypeError) as err:
            raise ConfigError(
                source, "channel", f"a channel that can be opened here ({_one_line(err)})"
            ) from err
        if self.interface == "udp_multicast" and not isinstance(bus, LoopbackUdpMulticastBus):
            bus = NoEchoBus(bus, channel=self.channel)
        if wire_time:
            from hil.busload import WireTimeBus  # busload imports this module

            bus = WireTimeBus(bus, self.bitrate)
        return bus


def _rebuild_bus_config(
    interface: str, channel: str, bitrate: int, port: int | None, extra: dict[str, object]
) -> BusConfig:
    return BusConfig(interface, channel, bitrate, port=port, extra=extra)


def _some_source_names_interface(path: str | None, context: str | None) -> bool:
    """Tell whether any python-can config source, as read by ``load_config``, names an interface.

    ``load_config`` raises on a missing interface, so the bench default can only be applied
    after asking the same sources in the same way.
    """
    layers: list[Mapping[str, Any]] = [
        can.rc,
        can.util.load_environment_config(context),
        can.util.load_environment_config(),
        can.util.load_file_config(path, context) if context else {},
        can.util.load_file_config(path),
    ]
    return any(layer.get("interface") or layer.get("bustype") for layer in layers)


class ForwardingBus(can.BusABC):
    """A python-can bus that hands everything to an inner bus; a base for wrappers.

    Filters set on the wrapper go to the inner bus (so kernel/hardware filtering still
    applies); :meth:`shutdown` also shuts the inner bus down.

    :param inner: the bus to delegate to; this wrapper owns it from now on.
    """

    def __init__(self, inner: can.BusABC) -> None:
        self.inner = inner  # before BusABC.__init__, which applies filters through it
        self._can_protocol = inner.protocol
        super().__init__(channel=inner.channel_info, can_filters=inner.filters)
        self.channel_info = f"{type(self).__name__}({inner.channel_info})"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send ``msg`` on the inner bus; ``timeout`` in s as for ``can.BusABC.send``."""
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.inner.recv(timeout), True  # the inner bus applied the filters

    def _apply_filters(self, filters: can.typechecking.CanFilters | None) -> None:
        self.inner.set_filters(filters)

    def flush_tx_buffer(self) -> None:
        """Flush the inner bus' transmit buffer."""
        self.inner.flush_tx_buffer()

    def fileno(self) -> int:
        """Return the inner bus' file descriptor (for ``can.Notifier``)."""
        return self.inner.fileno()

    @property
    def state(self) -> can.BusState:
        """The inner bus' state."""
        return self.inner.state

    @state.setter
    def state(self, new_state: can.BusState) -> None:
        self.inner.state = new_state

    def shutdown(self) -> None:
        """Stop periodic tasks of this wrapper, then shut the inner bus down."""
        try:
            super().shutdown()
        finally:
            self.inner.shutdown()


_echo_tags = itertools.count()


class NoEchoBus(ForwardingBus):
    """Drops the frames this bus object sent itself (for ``udp_multicast``).

    python-can's ``UdpMulticastBus`` leaves multicast loopback on (so that processes on one host
    hear each other), which makes every socket receive its own datagrams too; it refuses
    ``receive_own_messages=True`` and does nothing about the echo. Each frame sent here carries a
    per-bus tag in ``Message.channel`` (packed into the datagram by python-can); received frames
    with this bus' tag are dropped, the others get the group address as their channel.
    Frames from plain python-can senders (channel ``None``) are received as usual.

    :param inner: the ``udp_multicast`` bus; this wrapper owns it from now on.
    :param channel: channel set on received frames (the group address); default the inner
        bus' ``channel_info``.
    """

    def __init__(self, inner: can.BusABC, channel: str | None = None) -> None:
        super().__init__(inner)
        # unique per bus object, also across hosts and containers that reuse process ids
        self._tag = f"hil-{os.getpid()}-{next(_echo_tags)}-{secrets.token_hex(4)}"
        self._rx_channel = inner.channel_info if channel is None else channel
        if channel is not None:
            self.channel_info = f"{type(self).__name__}({channel})"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send a tagged copy of ``msg``; ``timeout`` in s as for ``can.BusABC.send``."""
        tagged = copy.copy(msg)
        tagged.channel = self._tag
        self.inner.send(tagged, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        remaining = timeout
        while True:
            msg = self.inner.recv(remaining)
            if msg is None:
                return None, True
            if msg.channel != self._tag:
                msg.channel = self._rx_channel
                return msg, True
            if deadline is not None:  # an echo: drain queued ones even when the time is up
                remaining = max(0.0, deadline - time.monotonic())


def bus_options(func: Callable[..., R]) -> Callable[..., R]:
    """Add python-can bus options to a click command and pass it one resolved ``bus_config``.

    Options: ``--interface/-i``, ``--channel/-c``, ``--bitrate/-b`` (bit/s), ``--port`` (UDP
    port for ``udp_multicast``), ``--can-config FILE`` (python-can config file). Unset options
    are filled by :meth:`BusConfig.resolve`; a bad combination is a click usage error.
    """

    @click.option(
        "--interface", "-i", default=None, help="python-can interface [default: udp_multicast]"
    )
    @click.option(
        "--channel", "-c", default=None, help="channel; for udp_multicast the multicast group"
    )
    @click.option(
        "--bitrate", "-b", type=click.IntRange(min=1), default=None, help="bit rate, bit/s"
    )
    @click.option(
        "--port", type=click.IntRange(1, 65535), default=None, help="UDP port for udp_multicast"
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
