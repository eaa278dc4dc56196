"""Streams each cycle's ground truth to a listening trial runner, never blocking the drive.

The drive connects to a Unix stream socket; every record is appended to an outgoing buffer
that is written without blocking once it holds ``batch_bytes`` or its oldest record is
``batch_age`` old: the runner does not need the truth within the cycle, and one write of a
hundred records wakes its receiver once instead of a hundred times (in lockstep each wake-up
is time taken from the cycle). If the reader falls behind so far that the buffer passes
``max_buffer`` bytes, records are dropped (and counted) rather than the drive being stalled.
"""

from __future__ import annotations

import contextlib
import socket
import time

from protocols import truth
from protocols.truth import AxisTruth


class TruthSender:
    """Connected to ``path``; :meth:`send` one record per node and cycle."""

    def __init__(
        self,
        path: str,
        *,
        max_buffer: int = 8 << 20,
        timeout: float = 5.0,
        batch_bytes: int = 8 << 10,
        batch_age: float = 0.05,
    ) -> None:
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.settimeout(timeout)
        self._sock.connect(path)
        self._sock.setblocking(False)
        self._pending = bytearray()
        self._max = max_buffer
        self._batch_bytes = batch_bytes
        self._batch_age = batch_age
        self._oldest = 0.0  # [s, monotonic] when the oldest pending record was queued
        self.sent = 0
        self.dropped = 0

    def send(self, node_id: int, state: AxisTruth) -> None:
        """Queue and (as far as the socket takes it) write one record."""
        if len(self._pending) > self._max:
            self._flush()  # the reader may have caught up
            if len(self._pending) > self._max:
                self.dropped += 1
                return
        if not self._pending:
            self._oldest = time.monotonic()
        self._pending += truth.encode(state, node_id)
        self.sent += 1
        if len(self._pending) >= self._batch_bytes or (
            time.monotonic() - self._oldest >= self._batch_age
        ):
            self._flush()

    def _flush(self) -> None:
        try:
            written = self._sock.send(self._pending)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._pending.clear()  # the reader went away: nothing more to deliver
            return
        del self._pending[:written]

    def close(self, timeout: float = 2.0) -> None:
        """Deliver what is pending (waiting at most ``timeout`` s), then close."""
        deadline = time.monotonic() + timeout
        while self._pending and time.monotonic() < deadline:
            self._flush()
            if self._pending:
                time.sleep(0.001)
        with contextlib.suppress(OSError):
            self._sock.close()
