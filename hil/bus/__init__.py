"""The CAN bus, the python-can way: one frozen configuration resolved from python-can's sources
(:mod:`hil.bus.config`), the host-confined ``udp_loopback`` interface plugin
(:mod:`hil.bus.loopback`), buses that wrap another (:mod:`hil.bus.wrappers`) and the bus-load
model of CAN 2.0 frames (:mod:`hil.bus.load`). Layers, lowest first: load, loopback, wrappers,
config; none imports a higher one."""

from hil.bus.config import (
    DEFAULT_BITRATE,
    DEFAULT_INTERFACE,
    DEFAULT_UDP_GROUP,
    DEFAULT_UDP_PORT,
    BusConfig,
    free_udp_port,
    socketcan_available,
)

__all__ = [
    "DEFAULT_BITRATE",
    "DEFAULT_INTERFACE",
    "DEFAULT_UDP_GROUP",
    "DEFAULT_UDP_PORT",
    "BusConfig",
    "free_udp_port",
    "socketcan_available",
]
