"""Bus configuration the way python-can users expect it.

One frozen :class:`BusConfig` is built at the edge (CLI options, trial file, test) and passed
down; :meth:`BusConfig.open` is the only place that turns it into a :class:`can.BusABC`, and
:meth:`BusConfig.to_json` hands the whole of it to another process (the emulated drive).

Unset fields are filled from python-can's own configuration sources, in python-can's order
(:func:`can.util.load_config`): explicit arguments, ``can.rc``, the environment variables
``CAN_INTERFACE`` / ``CAN_CHANNEL`` / ``CAN_BITRATE`` / ``CAN_CONFIG`` (JSON), then the config
file (``~/can.conf``, ``/etc/can.conf``, ``~/.can``, ``~/.canrc`` or the one given). If no source
names an interface, the bench default is ``udp_loopback`` (:mod:`hil.bus.loopback`), which links
the processes of one host (the controller and the emulated drive) over a UDP multicast group
confined to the loopback interface.

For the UDP buses the *channel* is the multicast group address and the UDP *port* is a
separate keyword; the port is what keeps two trials (or two tests) apart, so :class:`BusConfig`
carries it and :meth:`BusConfig.for_trial` picks a fresh one. Any other keyword (``spin_window``
of ``udp_loopback``, ``receive_own_messages``, ...) goes to the bus as it is, in ``extra``.
"""

from __future__ import annotations

import ipaddress
import itertools
import json
import os
import random
import socket
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final

import can
import can.util

from hil.bus.loopback import DEFAULT_GROUP, DEFAULT_PORT
from hil.bus.wrappers import NoEchoBus, WireTimeBus
from kernel.errors import ConfigError

__all__ = [
    "DEFAULT_BITRATE",
    "DEFAULT_INTERFACE",
    "DEFAULT_UDP_GROUP",
    "DEFAULT_UDP_PORT",
    "DEFAULT_VIRTUAL_CHANNEL",
    "BusConfig",
    "free_udp_port",
    "socketcan_available",
]

#: Interface used when no python-can configuration source names one (:mod:`hil.bus.loopback`).
DEFAULT_INTERFACE: Final = "udp_loopback"
#: Nominal bit rate, bit/s, when no source names one (CiA 402 drives usually run 1 Mbit/s).
DEFAULT_BITRATE: Final = 1_000_000
#: python-can's IPv4 udp_multicast group (administratively scoped): the bench's group.
DEFAULT_UDP_GROUP: Final = DEFAULT_GROUP
#: python-can's default udp_multicast port.
DEFAULT_UDP_PORT: Final = DEFAULT_PORT
#: Channel used for ``virtual`` when none is configured (python-can's own default name).
DEFAULT_VIRTUAL_CHANNEL: Final = "channel-0"

# Ports handed out by free_udp_port(): above the well-known/common service ports and below both
# the Linux ephemeral range (32768-60999) and the IANA dynamic range (49152-65535).
_TRIAL_PORTS: Final = range(20_000, 32_768)
_port_cursor = itertools.count(random.randrange(len(_TRIAL_PORTS)))

# Keys of python-can's merged configuration that BusConfig holds in its own fields.
_OWN_KEYS: Final = frozenset({"interface", "channel", "bitrate", "port"})
# The UDP multicast buses: a group as channel, a port.
_UDP: Final = frozenset({"udp_loopback", "udp_multicast"})
# Software buses that carry no bit timing; bitrate is not passed to them.
_NO_BITRATE: Final = frozenset({"virtual", *_UDP})
# Keys of ``extra`` that the bench takes for itself (see BusConfig.open), not the bus.
_BENCH_KEYS: Final = frozenset({"wire_time"})


def _one_line(err: BaseException) -> str:
    """Return ``err`` as one line: its type and its message with whitespace collapsed."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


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

    :param interface: python-can interface name (``udp_loopback``, ``udp_multicast``,
        ``virtual``, ``socketcan``, ``pcan``, ...).
    :param channel: interface-specific channel; for the UDP buses the multicast group
        (``udp_loopback``: an IPv4 group in 224.0.0.0/4; ``udp_multicast`` also IPv6 ff00::/8).
    :param bitrate: nominal bit rate, bit/s. Passed to hardware interfaces; for the software buses
        (``virtual``, the UDP buses) it is only used for bus-load accounting and by
        :class:`hil.bus.wrappers.WireTimeBus`.
    :param port: UDP port of the UDP buses (defaults to python-can's 43113); passed as the
        ``port`` keyword to other interfaces that take one (e.g. ``socketcand``) when set.
    :param extra: further keyword arguments for the python-can bus (from ``CAN_CONFIG``, the
        config file or the bench: ``spin_window``), read-only.
    """

    interface: str
    channel: str
    bitrate: int = DEFAULT_BITRATE
    port: int | None = field(default=None, kw_only=True)
    extra: Mapping[str, object] = field(default_factory=dict, kw_only=True, hash=False)

    def __post_init__(self) -> None:
        source = f"bus {self.interface}:{self.channel}"
        if self.interface not in can.VALID_INTERFACES:
            if self.interface == DEFAULT_INTERFACE:  # the bench's own plugin, not registered
                raise ConfigError(
                    source, "interface", "the bench's udp_loopback python-can plugin, which is "
                    "not registered: install the bench again (pip install -e .)",
                )  # fmt: skip
            names = ", ".join(sorted(can.VALID_INTERFACES))
            raise ConfigError(source, "interface", f"one of {names}")
        if isinstance(self.bitrate, bool) or not isinstance(self.bitrate, int) or self.bitrate <= 0:
            raise ConfigError(
                source, "bitrate", f"a positive integer in bit/s, got {self.bitrate!r}"
            )
        if self.interface in _UDP:
            self._check_group(source)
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

    def _check_group(self, source: str) -> None:
        try:
            group = ipaddress.ip_address(self.channel)
        except ValueError:
            group = None
        if self.interface == "udp_loopback":
            if group is None or group.version != 4 or not group.is_multicast:
                raise ConfigError(source, "channel", "an IPv4 multicast group (224.0.0.0/4)")
        elif group is None or not group.is_multicast:
            raise ConfigError(source, "channel", "an IP multicast group (224.0.0.0/4 or ff00::/8)")

    def __reduce__(self) -> tuple[Any, tuple[object, ...]]:
        # a mappingproxy does not pickle
        return _rebuild, (self.interface, self.channel, self.bitrate, self.port, dict(self.extra))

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
        :param channel: channel; ``None`` to look it up (default for the UDP buses: python-can's
            IPv4 group; for ``virtual``: ``"channel-0"``).
        :param bitrate: bit rate, bit/s; ``None`` to look it up (default 1 Mbit/s).
        :param port: UDP port of the UDP buses; ``None`` to look it up (default 43113).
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
            if name in _UDP:
                raw_channel = DEFAULT_UDP_GROUP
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
    def for_trial(cls, bitrate: int = DEFAULT_BITRATE, group: str = DEFAULT_UDP_GROUP) -> BusConfig:
        """Return a ``udp_loopback`` config on a fresh port, so that trials do not hear each other.

        :param bitrate: nominal bit rate for load accounting and wire-time emulation, bit/s.
        :param group: IPv4 multicast group; default python-can's.
        """
        return cls("udp_loopback", group, bitrate, port=free_udp_port())

    def with_extra(self, **extra: object) -> BusConfig:
        """A copy with these bus keyword arguments added (or replaced)."""
        return BusConfig(
            self.interface,
            self.channel,
            self.bitrate,
            port=self.port,
            extra={**self.extra, **extra},
        )

    # -- hand-over ------------------------------------------------------------------------------

    def to_json(self) -> str:
        """The whole configuration as one line of JSON, for another process (:meth:`from_json`).

        :raises ConfigError: if a value of ``extra`` has no JSON form.
        """
        data = {
            "interface": self.interface,
            "channel": self.channel,
            "bitrate": self.bitrate,
            "port": self.port,
            "extra": dict(self.extra),
        }
        try:
            return json.dumps(data, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as err:
            raise ConfigError(
                f"bus {self.describe()}", "extra", f"values with a JSON form ({_one_line(err)})"
            ) from err

    @classmethod
    def from_json(cls, text: str, source: str = "bus configuration") -> BusConfig:
        """The configuration :meth:`to_json` wrote; nothing is looked up.

        :raises ConfigError: if ``text`` is not such a configuration.
        """
        try:
            data = json.loads(text)
            fields = {k: data[k] for k in ("interface", "channel", "bitrate", "port", "extra")}
        except (ValueError, TypeError, KeyError) as err:
            raise ConfigError(source, "-", f"a BusConfig in JSON ({_one_line(err)})") from err
        if len(data) != len(fields) or not isinstance(fields["extra"], dict):
            raise ConfigError(source, "-", "a BusConfig in JSON (its five keys only)")
        extra = fields.pop("extra")
        port = fields.pop("port")
        return cls(**fields, port=port, extra=extra)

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
        kwargs.update((k, v) for k, v in self.extra.items() if k not in _BENCH_KEYS)
        return kwargs

    def describe(self) -> str:
        """Return a short label such as ``udp_loopback:239.74.163.2:24567 @ 1000000 bit/s``."""
        port = "" if self.port is None else f":{self.port}"
        return f"{self.interface}:{self.channel}{port} @ {self.bitrate} bit/s"

    def open(self) -> can.BusABC:
        """Open the bus with ``can.Bus``; the caller shuts it down (``with cfg.open() as bus``).

        python-can's plain ``udp_multicast`` is wrapped in :class:`~hil.bus.wrappers.NoEchoBus`,
        because a multicast socket also receives the datagrams it sent itself and a CAN
        controller does not (``udp_loopback`` drops them itself). ``extra={"wire_time": True}``
        (or ``wire_time = True`` in a python-can config file) makes every send take the frame's
        time on a wire at ``bitrate`` (:class:`~hil.bus.wrappers.WireTimeBus`).

        :raises ConfigError: if the interface cannot be loaded or the channel cannot be opened,
            with a one-line message; the python-can or OS error is chained.
        """
        source = f"bus {self.describe()}"
        try:
            bus = can.Bus(**self.bus_kwargs())
        except NotImplementedError as err:  # CanInterfaceNotImplementedError is one too
            raise ConfigError(
                source, "interface", f"an interface usable here ({_one_line(err)})"
            ) from err
        except (can.CanInitializationError, OSError, ValueError, TypeError) as err:
            raise ConfigError(
                source, "channel", f"a channel that can be opened here ({_one_line(err)})"
            ) from err
        if self.interface == "udp_multicast":
            bus = NoEchoBus(bus, channel=self.channel)
        if _flag(source, "wire_time", self.extra.get("wire_time", False)):
            bus = WireTimeBus(bus, self.bitrate)
        return bus


def _rebuild(
    interface: str, channel: str, bitrate: int, port: int | None, extra: dict[str, object]
) -> BusConfig:
    return BusConfig(interface, channel, bitrate, port=port, extra=extra)


_FLAGS: Final = {"1": True, "true": True, "yes": True, "on": True,
                 "0": False, "false": False, "no": False, "off": False}  # fmt: skip


def _flag(source: str, key: str, value: object) -> bool:
    """A flag from python-can's config sources (a file gives the string ``"True"``).

    :raises ConfigError: for anything but a bool, 0/1 or one of those words.
    """
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in _FLAGS:
        return _FLAGS[value.strip().lower()]
    raise ConfigError(source, key, f"true or false, got {value!r}")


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
