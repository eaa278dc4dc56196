"""``udp_loopback``: python-can's ``udp_multicast`` datagrams, confined to this host, without
self-reception; a python-can interface plugin.

python-can's ``udp_multicast`` joins its multicast group on the default network interface and
sends with a hop limit of 1, so its frames reach the local network segment; and every socket
hears its own datagrams back. Between the processes of one bench run on one machine (the
controller and the emulated drive) the traffic should never leave the host, and a node should
behave like a CAN controller, which does not receive what it sent.

:class:`LoopbackUdpBus` speaks the same datagrams (python-can's msgpack packing,
:func:`can.interfaces.udp_multicast.utils.pack_message` / ``unpack_message``) on an IPv4 group
and port, with its own two sockets: it receives on one that joins the group on the loopback
interface only, and sends from a second one bound to 127.0.0.1 with a TTL of 0, so that no
datagram leaves the host; datagrams from its own sending socket are dropped on arrival, before
they are decoded. It is registered under the ``can.interface`` entry point as ``udp_loopback``::

    bus = can.Bus(interface="udp_loopback", channel="239.74.163.2", port=24000)
    python -m can.logger -i udp_loopback -c 239.74.163.2 --bus-kwargs port=24000

Datagrams that are not CAN frames (another program on the port) are counted in
:attr:`LoopbackUdpBus.undecodable` and skipped, as a CAN controller never sees them.
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import select
import socket
import struct
import time
from typing import Any, Final

import can
from can.interfaces.udp_multicast.utils import pack_message, unpack_message
from can.typechecking import AutoDetectedConfig

__all__ = ["DEFAULT_GROUP", "DEFAULT_PORT", "SPIN_WINDOW", "LoopbackUdpBus"]

LOOPBACK: Final = "127.0.0.1"
DEFAULT_GROUP: Final = "239.74.163.2"
"""python-can's IPv4 ``udp_multicast`` group (administratively scoped)."""
DEFAULT_PORT: Final = 43113
"""python-can's ``udp_multicast`` port."""
SPIN_WINDOW: Final = 0.002
"""[s] after a datagram during which a waiting receiver polls instead of sleeping."""
RECEIVE_BUFFER: Final = 1 << 20
"""[bytes] socket receive buffer: a burst of frames waits there instead of being dropped."""
MAX_DATAGRAM: Final = 4096
"""[bytes] largest datagram read (a packed CAN FD frame is well below)."""
SO_TIMESTAMPNS: Final = 35
"""Linux socket option: stamp each received datagram with its arrival (struct timespec)."""
_TIMESPEC: Final = struct.Struct("@ll")
_ANCILLARY_SIZE: Final = socket.CMSG_SPACE(_TIMESPEC.size)

_yield = os.sched_yield


def _refused(why: str) -> can.CanInitializationError:
    return can.CanInitializationError(f"udp_loopback: {why}")


def _float(name: str, value: object) -> float:
    """A keyword argument as a float (config files and ``--bus-kwargs`` give strings)."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as err:
        raise _refused(f"{name} must be a number, got {value!r}") from err
    if not number >= 0.0:
        raise _refused(f"{name} must be >= 0, got {value!r}")
    return number


def _flag(name: str, value: object) -> bool:
    """A keyword argument as a bool (config files and ``--bus-kwargs`` give strings)."""
    if isinstance(value, bool):
        return value
    words = {"1": True, "true": True, "yes": True, "0": False, "false": False, "no": False}
    if isinstance(value, str) and value.strip().lower() in words:
        return words[value.strip().lower()]
    raise _refused(f"{name} must be true or false, got {value!r}")


def _receiver(group: str, port: int, *, arrival_stamps: bool) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if hasattr(socket, "SO_REUSEPORT"):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        sock.bind(("", port))
        membership = socket.inet_aton(group) + socket.inet_aton(LOOPBACK)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        sock.setblocking(False)
    except OSError:
        sock.close()
        raise
    if arrival_stamps:
        with contextlib.suppress(OSError):  # Linux: the kernel stamps each datagram's arrival
            sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    return sock


def _arrival(ancillary: list[tuple[int, int, bytes]]) -> float:
    """A datagram's time [s, epoch]: the kernel's arrival stamp (SO_TIMESTAMPNS) when it gave
    one (``arrival_stamps``), else now, when it is read."""
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(data) >= _TIMESPEC.size:
            seconds, nanoseconds = _TIMESPEC.unpack_from(data)
            return float(seconds) + float(nanoseconds) * 1e-9
    return time.time()


def _sender() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, struct.pack("@I", 0))
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(LOOPBACK))
        sock.bind((LOOPBACK, 0))
    except OSError:
        sock.close()
        raise
    return sock


class LoopbackUdpBus(can.BusABC):
    """A CAN bus between the processes of this host: an IPv4 multicast ``channel`` (group) and
    UDP ``port`` (what keeps one trial's bus apart from another's).

    :param channel: IPv4 multicast group, default python-can's 239.74.163.2.
    :param port: UDP port, default python-can's 43113.
    :param spin_window: [s] how long after a datagram a waiting receiver polls the socket
        instead of sleeping in ``select`` (waking a sleeping process takes the kernel a part of
        a lockstep cycle); 0: always sleep (processes sharing cores).
    :param fd: carry CAN FD frames (else they are refused on send and dropped on receipt).
    :param arrival_stamps: stamp each received frame with its arrival, the kernel's time
        (SO_TIMESTAMPNS, Linux), instead of the time it was read: a receiver behind on its
        queue (an emulated drive's SYNC watchdog) then still sees when each frame came; such
        stamps need not rise in the order frames are read (off by default).
    :param receive_own_messages: must be false: a node does not hear its own frames.
    :param can_filters: see :meth:`can.BusABC.set_filters` (applied in Python).
    """

    def __init__(
        self,
        channel: str = DEFAULT_GROUP,
        port: int | str = DEFAULT_PORT,
        *,
        spin_window: float | str = SPIN_WINDOW,
        fd: bool | str = True,
        arrival_stamps: bool | str = False,
        receive_own_messages: bool | str = False,
        can_filters: can.typechecking.CanFilters | None = None,
        **kwargs: Any,
    ) -> None:
        try:
            group = ipaddress.ip_address(channel)
        except ValueError:
            group = None
        if group is None or group.version != 4 or not group.is_multicast:
            raise _refused(
                f"channel must be an IPv4 multicast group (224.0.0.0/4), got {channel!r}"
            )
        try:
            number = int(port)
        except (TypeError, ValueError) as err:
            raise can.CanInitializationError(
                f"udp_loopback: port must be an integer, got {port!r}"
            ) from err
        if not 0 < number < 65536:
            raise can.CanInitializationError(
                f"udp_loopback: port must be in 1..65535, got {port!r}"
            )
        self.group, self.port = str(group), number
        self.spin_window = _float("spin_window", spin_window)
        self.arrival_stamps = _flag("arrival_stamps", arrival_stamps)
        if _flag("receive_own_messages", receive_own_messages):
            raise _refused("receive_own_messages is not supported (a node does not hear itself)")
        carries_fd = _flag("fd", fd)
        self.undecodable = 0
        try:
            self._rx = _receiver(self.group, self.port, arrival_stamps=self.arrival_stamps)
        except OSError as err:
            raise can.CanInitializationError(
                f"udp_loopback: cannot join {channel}:{port} ({err})"
            ) from err
        try:
            self._tx = _sender()
        except OSError as err:
            self._rx.close()
            raise can.CanInitializationError(
                f"udp_loopback: cannot send on loopback ({err})"
            ) from err
        self._own = self._tx.getsockname()
        self._destination = (self.group, self.port)
        self._last_arrival = -1.0  # [s, monotonic]
        self._closed = False
        super().__init__(channel=self.group, can_filters=can_filters, **kwargs)
        self._can_protocol = can.CanProtocol.CAN_FD if carries_fd else can.CanProtocol.CAN_20
        self.channel_info = f"udp_loopback {self.group}:{self.port}"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send ``msg`` to every other bus on this group and port (``timeout`` is unused: a
        datagram to loopback does not block)."""
        if msg.is_fd and self._can_protocol is not can.CanProtocol.CAN_FD:
            raise can.CanOperationError("udp_loopback: CAN FD is off on this bus")
        data = pack_message(msg)
        try:
            sent = self._tx.sendto(data, self._destination)
        except OSError as err:
            raise can.CanOperationError(f"udp_loopback: send failed ({err})") from err
        if sent < len(data):
            raise can.CanTimeoutError("udp_loopback: datagram cut short")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        while True:
            datagram = self._datagram(timeout)
            if datagram is None:
                return None, False
            data, stamp = datagram
            try:
                msg = unpack_message(data, replace={"timestamp": stamp}, check=True)
            except Exception:  # whatever msgpack or can.Message make of foreign bytes
                self.undecodable += 1
                continue
            if msg.is_fd and self._can_protocol is not can.CanProtocol.CAN_FD:
                continue
            msg.channel = self.group
            return msg, False

    def _datagram(self, timeout: float | None) -> tuple[bytes, float] | None:
        """The next datagram from another socket and its arrival time [s, epoch], waiting at
        most ``timeout`` [s]: polling while traffic flows (within ``spin_window`` of the last
        arrival), else asleep in ``select``."""
        now = time.monotonic()
        deadline = None if timeout is None else now + timeout
        sock = self._rx
        while True:
            try:
                data, ancillary, _, sender = sock.recvmsg(MAX_DATAGRAM, _ANCILLARY_SIZE)
            except BlockingIOError:
                now = time.monotonic()
                remaining = None if deadline is None else deadline - now
                if remaining is not None and remaining <= 0.0:
                    return None
                if now - self._last_arrival < self.spin_window:
                    _yield()  # let a process waiting for this core run (others' trials)
                    continue
                try:
                    ready, _, _ = select.select([sock], [], [], remaining)
                except OSError as err:
                    raise can.CanOperationError(f"udp_loopback: wait failed ({err})") from err
                if not ready:
                    return None
                continue
            except OSError as err:
                raise can.CanOperationError(f"udp_loopback: receive failed ({err})") from err
            if sender == self._own:
                continue  # our own datagram, looped back: a CAN controller does not see it
            self._last_arrival = time.monotonic()
            return data, _arrival(ancillary)

    def fileno(self) -> int:
        """The receiving socket (for ``can.Notifier``)."""
        return self._rx.fileno()

    def shutdown(self) -> None:
        """Close both sockets; idempotent."""
        if self._closed:
            return
        self._closed = True
        super().shutdown()
        for sock in (self._rx, self._tx):
            with contextlib.suppress(OSError):
                sock.close()

    @staticmethod
    def _detect_available_configs() -> list[AutoDetectedConfig]:
        return [{"interface": "udp_loopback", "channel": DEFAULT_GROUP}]
