"""Buses that wrap another python-can bus: the base that forwards everything, one that drops a
bus' own echo (python-can's ``udp_multicast``), one that takes a frame's time on the wire."""

from __future__ import annotations

import copy
import itertools
import os
import secrets
import threading
import time

import can

from hil.bus.load import ERROR_FRAME_BITS, MAX_DLC, check_bitrate, frame_bits
from kernel.params import check_number

__all__ = ["ForwardingBus", "NoEchoBus", "WireTimeBus"]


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


def _wait_until(deadline: float, spin_s: float) -> None:
    """Wait until ``time.perf_counter() >= deadline``: sleep, then spin the last ``spin_s``, s.

    ``time.sleep`` alone overshoots by tens of microseconds on Linux and more elsewhere; the
    spin yields the GIL (``sleep(0)``) so that receiver threads keep running.
    """
    while True:
        left = deadline - time.perf_counter()
        if left <= 0.0:
            return
        time.sleep(left - spin_s if left > spin_s else 0.0)


class WireTimeBus(ForwardingBus):
    """A bus wrapper whose ``send`` takes as long as the frame would on a real CAN wire.

    Each ``send`` waits the frame's time at ``bitrate`` (worst-case stuffing by default) and
    then hands the frame to the inner bus, so the receiver gets it when its last bit would
    have passed; sends from several threads are serialised as on one wire. This models only the
    frames sent through this object: two processes each wrapping their own bus do not see each
    other's wire time (no arbitration). Receiving, filters and shutdown go to the inner bus.

    :param inner: bus to wrap (e.g. a ``udp_multicast`` or ``virtual`` bus); owned from now on.
    :param bitrate: bit rate to emulate, bit/s.
    :param worst_case_stuffing: charge worst-case stuff bits (default) or none (nominal).
    :param spin_s: last part of each wait that is spent polling the clock, s.
    """

    def __init__(
        self,
        inner: can.BusABC,
        bitrate: int,
        *,
        worst_case_stuffing: bool = True,
        spin_s: float = 200e-6,
    ) -> None:
        check_bitrate("WireTimeBus", bitrate)
        check_number("WireTimeBus", "spin_s", spin_s, "s", at_least=0.0)
        super().__init__(inner)
        self.bitrate = bitrate
        self.worst_case_stuffing = worst_case_stuffing
        self.spin_s = spin_s
        self._wire = threading.Lock()

    def frame_time_s(self, msg: can.Message) -> float:
        """Return the time ``msg`` holds the wire at this bus' bit rate, s."""
        if msg.is_error_frame:
            bits = ERROR_FRAME_BITS
        else:
            data_bytes = 0 if msg.is_remote_frame else min(msg.dlc, MAX_DLC)
            bits = frame_bits(data_bytes, msg.is_extended_id, self.worst_case_stuffing)
        return bits / self.bitrate

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Hold the wire for the frame's time, then send ``msg`` on the inner bus.

        :param timeout: longest wait for the wire while another thread sends, s; ``None``
            waits as long as needed.
        :raises can.CanOperationError: for CAN FD frames (not modelled).
        :raises can.CanTimeoutError: if the wire stays busy longer than ``timeout``.
        """
        if msg.is_fd:
            raise can.CanOperationError("WireTimeBus models CAN 2.0 frames, not CAN FD")
        duration = self.frame_time_s(msg)
        if not self._wire.acquire(timeout=-1.0 if timeout is None else timeout):
            raise can.CanTimeoutError(f"wire busy for more than {timeout} s")
        try:
            _wait_until(time.perf_counter() + duration, self.spin_s)
            self.inner.send(msg, timeout)
        finally:
            self._wire.release()
