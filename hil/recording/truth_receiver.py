"""The runner's end of the emulated drive's ground-truth stream (:mod:`protocols.truth`).

A Unix stream socket in a private temporary folder; one thread accepts the drive's connection
and reads the stream until the drive closes it or :meth:`close` is called. Records go to a
callback: from that thread, or (``deferred``) from whoever calls :meth:`pump`, so that a
lockstep loop decodes them in its idle time instead of a thread taking the GIL from it.
"""

from __future__ import annotations

import collections
import contextlib
import os
import socket
import tempfile
import threading
from collections.abc import Callable, Iterator

from protocols.truth import DriveTruth, TruthDecoder

TruthCallback = Callable[[DriveTruth], None]


class TruthReceiver:
    """Listens on :attr:`path`; calls ``on_record`` for each record received (in the reading
    thread, or with ``deferred`` in :meth:`pump` and :meth:`close`)."""

    def __init__(self, on_record: TruthCallback, *, deferred: bool = False) -> None:
        self._folder = tempfile.TemporaryDirectory(prefix="hil-truth-")
        self.path = os.path.join(self._folder.name, "truth.sock")
        self._server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._server.bind(self.path)
        self._server.listen(1)
        self._server.settimeout(0.2)
        self._on_record = on_record
        self._stop = threading.Event()
        self._decoder = TruthDecoder()
        self._deferred = deferred
        self._chunks: collections.deque[bytes] = collections.deque()
        self._pending: Iterator[DriveTruth] = iter(())
        self.records = 0
        self._thread = threading.Thread(target=self._run, name="truth-receiver")
        self._thread.start()

    def _run(self) -> None:
        conn = None
        while conn is None and not self._stop.is_set():
            try:
                conn, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
        if conn is None:
            return
        conn.settimeout(0.2)
        with conn:
            while True:
                try:
                    data = conn.recv(1 << 16)
                except TimeoutError:
                    if self._stop.is_set():
                        return
                    continue
                except OSError:
                    return
                if not data:
                    return  # the drive closed the stream: everything has arrived
                if self._deferred:
                    self._chunks.append(data)
                    continue
                for record in self._decoder.feed(data):
                    self.records += 1
                    self._on_record(record)

    @property
    def malformed(self) -> int:
        """Records that arrived broken (of the wrong shape, a value of the wrong kind or out
        of bounds) and were skipped."""
        return self._decoder.malformed

    def pump(self, limit: int) -> int:
        """Hand up to ``limit`` received records to the callback (deferred mode); return how
        many."""
        done = 0
        while done < limit:
            record = next(self._pending, None)
            if record is None:
                if not self._chunks:
                    break
                self._pending = self._decoder.feed(self._chunks.popleft())
                continue
            self.records += 1
            self._on_record(record)
            done += 1
        return done

    def close(self, timeout: float = 5.0) -> None:
        """Wait up to ``timeout`` s for the drive to close the stream, then stop (and hand
        over every record still waiting)."""
        self._thread.join(timeout)
        self._stop.set()
        self._thread.join()
        while self.pump(1 << 16):
            pass
        with contextlib.suppress(OSError):
            self._server.close()
        self._folder.cleanup()
