"""The CAN bus, the python-can way: one frozen configuration resolved from python-can's sources
(:mod:`hil.bus.config`), the host-confined ``udp_loopback`` interface plugin
(:mod:`hil.bus.loopback`), buses that wrap another (:mod:`hil.bus.wrappers`) and the bus-load
model of CAN 2.0 frames (:mod:`hil.bus.load`). Layers, lowest first: load, loopback, wrappers,
config; none imports a higher one.

The configuration's names are loaded on first use (``from hil.bus import BusConfig``), so that
the bus-load model can be had without python-can.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hil.bus.config import (
        DEFAULT_BITRATE,
        DEFAULT_INTERFACE,
        DEFAULT_UDP_GROUP,
        DEFAULT_UDP_PORT,
        DEFAULT_VIRTUAL_CHANNEL,
        BusConfig,
        free_udp_port,
        socketcan_available,
    )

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


def __getattr__(name: str) -> Any:
    if name in __all__:
        from hil.bus import config

        return getattr(config, name)
    raise AttributeError(f"module 'hil.bus' has no attribute {name!r}")
