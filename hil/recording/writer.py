"""The recorder: one MCAP file per trial, written by a thread so that the caller never waits.

Crash safety
------------
* The file is opened with a write-through stream: every ``write`` the MCAP writer makes (the
  header, each metadata record and attachment, each finished chunk and its message index) is
  handed to the operating system at once. Messages reach the file only inside chunks, so the
  writer makes a ``write`` per chunk, not per message.
* Chunks are small (default 256 KiB before compression) and a chunk is also closed when its
  oldest message is ``max_chunk_age_s`` old (default 0.1 s), so at most that much recording
  sits in the process when it dies, plus what is queued: with ``thread_backlog`` up to that
  many records while a loop calls :meth:`Recorder.write_some` (2048 in lockstep trials), none
  once the loop has stopped calling it for ``max(2 poll_s, 0.1 s)``.
* :meth:`Recorder.close` (also run by ``__exit__``, on exceptions and on Ctrl-C) drains the
  queue, writes the metadata records given on the way (:meth:`Recorder.add_metadata`), the
  final one ``"recorder"`` (records written, dropped, rejected) and the summary, index and
  footer. If the main thread ends without closing the recorder,
  the writer thread notices and finishes the file itself.
* If the process is killed (SIGKILL, power cut aside), the file lacks its summary and footer,
  but every chunk written before the kill is complete on disk (in the OS page cache);
  :func:`hil.recording.reader.read_recording` reads them sequentially and reports
  ``truncated=True``. Lost: the records still in the queue and in the unfinished chunk.

Threads
-------
:meth:`Recorder.record` puts the record on a bounded, lock-free :class:`collections.deque` and
returns; when the queue is full the record is counted as dropped. The writer thread (not a
daemon; :meth:`Recorder.close` joins it) encodes records to JSON, adds them to the MCAP
writer and yields the GIL between small batches so that it delays a control loop as little as
possible.

Derived topics
--------------
Every recording has a ``/log`` channel (:meth:`Recorder.log`: the trial's events, Foxglove's
Log schema) and a ``/can/pdo`` channel. Given a :class:`~hil.recording.pdo_decoder.
FrameDecoder` (:meth:`Recorder.decode_frames`), the recorder decodes the frames it writes to
``/can/frames`` as it writes them (in whichever thread writes, never in :meth:`Recorder.record`)
and writes what they give: the PDO signals of each SYNC period to ``/can/pdo``, EMCY frames and
power-state changes to ``/log``. A ``live`` sink (:mod:`hil.recording.live`) gets every message
written, as its topic, log time and JSON bytes.
"""

from __future__ import annotations

import io
import json
import operator
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Final, Literal, Self

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType

import hil
from hil.recording.chunk_writer import ChunkWriter
from hil.recording.errors import (
    RecorderClosedError,
    RecordingExistsError,
    RecordingWriteError,
    RecordMismatchError,
)
from hil.recording.log_topic import (
    LOG_SCHEMA_NAME,
    LOG_TOPIC,
    LogEntry,
    encode_log,
    log_json_schema,
)
from hil.recording.pdo_decoder import Derived, FrameDecoder, FrameDecoders
from hil.recording.schemas import (
    FRAMES_TOPIC,
    MESSAGE_ENCODING,
    SCHEMA_ENCODING,
    TOPICS,
    Record,
    encode_record,
)
from kernel.errors import ConfigError
from kernel.params import check_integer, check_number

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_MAX_CHUNK_AGE_S",
    "DEFAULT_QUEUE_SIZE",
    "RECORDER_METADATA",
    "Compression",
    "LiveSink",
    "Recorder",
    "RecorderStats",
]

#: Uncompressed bytes of messages after which a chunk is written.
DEFAULT_CHUNK_SIZE: Final = 256 * 1024
#: Age of the oldest message in the unfinished chunk after which the chunk is written, s.
DEFAULT_MAX_CHUNK_AGE_S: Final = 0.1
#: Records the queue holds before record() starts dropping.
DEFAULT_QUEUE_SIZE: Final = 65536
#: Name of the metadata record the recorder writes when it closes (reserved).
RECORDER_METADATA: Final = "recorder"

Compression = Literal["zstd", "lz4", "none"]
LiveSink = Callable[[str, int, bytes], None]
"""Called with every message written: topic, log time [ns], its JSON bytes."""
_COMPRESSION: Final = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
_MAX_LOG_TIME: Final = 2**63 - 1  # int64 ns: up to the year 2262
_BATCH: Final = 16  # records written between yields of the GIL


@dataclass(frozen=True)
class RecorderStats:
    """Counts of records so far.

    :param written: records added to the file.
    :param dropped: records not taken because the queue was full (or came after close).
    :param rejected: records the writer thread could not encode (a field of the wrong type).
    :param queued: records waiting in the queue.
    """

    written: int
    dropped: int
    rejected: int
    queued: int


class _WriteThroughFile(io.BufferedWriter):
    """A buffered file whose every ``write`` is flushed to the OS before it returns.

    The MCAP writer builds each record (a whole chunk, a metadata record) in memory and writes
    it with one call, so this costs one system call per record, not per message. ``writes``
    counts the calls, which tells the recorder when a chunk went out.
    """

    writes = 0

    def write(self, buffer: bytes | bytearray | memoryview, /) -> int:  # type: ignore[override]
        count = super().write(buffer)
        self.flush()
        self.writes += 1
        return count


@dataclass
class _Channel:
    topic: str
    record_type: type[Any]
    encode: Callable[[Any], bytes]
    channel_id: int
    written: int = 0


class Recorder:
    """Record a trial to one MCAP file without blocking the caller.

    Use as a context manager; the file is complete when the ``with`` block ends, also by an
    exception::

        with Recorder(path, metadata={"trial": {"name": "sine"}}) as rec:
            rec.record(CYCLE_TOPIC, t_ns, ControllerCycle(...))

    :param path: the ``.mcap`` file to create.
    :param metadata: MCAP metadata records written first, by name (e.g. ``"trial"``,
        ``"plant"``, ``"software"``, ``"host"``), each a map of strings to strings. The name
        ``"recorder"`` is reserved for the record written at close.
    :param attachments: files to embed, as ``(name, data, media_type)``, e.g.
        ``("trial.toml", data, "application/toml")``.
    :param chunk_size: uncompressed bytes of messages per chunk, > 0.
    :param max_chunk_age_s: a chunk is written when its oldest message is this old, s, > 0.
    :param queue_size: records the queue holds before :meth:`record` drops, > 0.
    :param compression: chunk compression.
    :param overwrite: replace an existing file instead of refusing.
    :param poll_s: how long the writer thread sleeps when the queue is empty, s, > 0.
    :param thread_backlog: records the writer thread leaves in the queue for
        :meth:`write_some` while it is being called (a lockstep loop writes in its waits; the
        thread then only takes what those leave over beyond this backlog, and everything once
        the calls stop or the recorder closes), 0 <= thread_backlog < queue_size.
    :param live: called with every message written (topic, log time, JSON), e.g. a live
        view's publisher; in the thread that writes. If it raises, it is called no more and
        the recording goes on (metadata ``recorder``, ``live_stopped``: why).
    :raises RecordingExistsError: if ``path`` exists and ``overwrite`` is False.
    :raises RecordingWriteError: if the file cannot be created or written.
    :raises ConfigError: for malformed metadata, attachments or options.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        metadata: Mapping[str, Mapping[str, str]],
        attachments: Sequence[tuple[str, bytes, str]] = (),
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        max_chunk_age_s: float = DEFAULT_MAX_CHUNK_AGE_S,
        queue_size: int = DEFAULT_QUEUE_SIZE,
        compression: Compression = "zstd",
        overwrite: bool = False,
        poll_s: float = 0.002,
        thread_backlog: int = 0,
        live: LiveSink | None = None,
    ) -> None:
        self.path = Path(path)
        source = f"Recorder({self.path})"
        meta = _check_metadata(source, metadata)
        files = _check_attachments(source, attachments)
        _check_options(source, chunk_size, queue_size, thread_backlog, compression)
        for key, seconds in (("max_chunk_age_s", max_chunk_age_s), ("poll_s", poll_s)):
            check_number(source, key, seconds, "s", above=0.0)

        self._queue: deque[tuple[_Channel, int, Record | LogEntry]] = deque()
        self._live = live
        self._decoder: FrameDecoder | FrameDecoders | None = None
        self._queue_size = queue_size
        self._max_chunk_age_s = float(max_chunk_age_s)
        self._poll_s = float(poll_s)
        self._thread_backlog = thread_backlog
        self._backlog_hold = max(2.0 * self._poll_s, 0.1)  # [s] see thread_backlog
        self._caller_seen = -float("inf")  # monotonic time of the last write_some call
        self._dropped = 0
        self._drop_lock = threading.Lock()
        self._written = 0
        self._rejected = 0
        self._first_rejection = ""
        self._live_failure = ""  # why the live sink was dropped, if it was
        self._error: RecordingWriteError | None = None
        self._closing = False
        self._close_lock = threading.Lock()
        self._write_lock = threading.Lock()  # the MCAP writer: the thread or write_some
        self._stop = threading.Event()
        self._chunk_opened: float | None = None  # monotonic time of the oldest unwritten msg
        self._closing_metadata: dict[str, dict[str, str]] = {}  # add_metadata, for close
        self._started_ns = time.time_ns()

        self._started_metadata = frozenset(meta)
        self._file = self._open(overwrite)
        try:
            self._mcap = ChunkWriter(
                self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression]
            )
            self._channels = self._start(meta, files)
        except Exception as err:
            self._file.close()
            self.path.unlink(missing_ok=True)
            raise RecordingWriteError(self.path, f"cannot start the recording: {err}") from err
        self._thread = threading.Thread(
            target=self._run, name=f"recorder {self.path.name}", daemon=False
        )
        self._thread.start()

    def _start(
        self, meta: dict[str, dict[str, str]], files: Sequence[tuple[str, bytes, str]]
    ) -> dict[str, _Channel]:
        """Header, metadata, attachments, then a schema and a channel per topic."""
        self._mcap.start(library=f"friction-hil-bench/{hil.__version__} {LIBRARY_IDENTIFIER}")
        for name, data in meta.items():
            self._mcap.add_metadata(name, data)
        for name, blob, media_type in files:
            self._mcap.add_attachment(self._started_ns, self._started_ns, name, media_type, blob)
        channels = {}
        for spec in TOPICS.values():
            schema_id = self._mcap.register_schema(
                spec.schema_name, SCHEMA_ENCODING, spec.schema_data()
            )
            channel_id = self._mcap.register_channel(spec.topic, MESSAGE_ENCODING, schema_id)
            channels[spec.topic] = _Channel(spec.topic, spec.record_type, encode_record, channel_id)
        log_schema = json.dumps(log_json_schema(), indent=1).encode()
        schema_id = self._mcap.register_schema(LOG_SCHEMA_NAME, SCHEMA_ENCODING, log_schema)
        channel_id = self._mcap.register_channel(LOG_TOPIC, MESSAGE_ENCODING, schema_id)
        channels[LOG_TOPIC] = _Channel(LOG_TOPIC, LogEntry, encode_log, channel_id)
        self._frames = channels[FRAMES_TOPIC]
        return channels

    def _open(self, overwrite: bool) -> _WriteThroughFile:
        try:
            raw = io.FileIO(self.path, "w" if overwrite else "x")
        except FileExistsError as err:
            raise RecordingExistsError(self.path, "exists already") from err
        except OSError as err:
            raise RecordingWriteError(
                self.path, f"cannot create the recording: {err.strerror or err}"
            ) from err
        return _WriteThroughFile(raw)

    # -- the caller's side ----------------------------------------------------------------

    def record(self, topic: str, log_time_ns: int, record: Record) -> bool:
        """Queue one record for ``topic``; never waits.

        :param topic: one of :data:`hil.recording.schemas.TOPICS`.
        :param log_time_ns: log time, integer ns (0 .. 2**63 - 1).
        :param record: the record of that topic's type.
        :returns: True if queued, False if dropped because the queue was full (counted in
            :attr:`stats` and in the file's ``"recorder"`` metadata).
        :raises RecordMismatchError: for an unknown topic, a record of the wrong type or a
            log time that is not an integer in range.
        :raises RecorderClosedError: after :meth:`close`.
        """
        channel = self._channels.get(topic)
        if channel is None or channel.topic == LOG_TOPIC or type(record) is not channel.record_type:
            raise RecordMismatchError(self.path, _mismatch(topic, record))
        if type(log_time_ns) is not int:
            try:
                log_time_ns = operator.index(log_time_ns)
            except TypeError as err:
                raise RecordMismatchError(
                    self.path, f"log time must be an integer in ns, got {log_time_ns!r}"
                ) from err
        return self._enqueue(channel, log_time_ns, record)

    def log(self, entry: LogEntry) -> bool:
        """Queue one event for ``/log`` (log time: its ``time_ns``); never waits.

        :returns: True if queued, False if dropped because the queue was full.
        :raises RecordMismatchError: for a time outside 0 .. 2**63 - 1 ns.
        :raises RecorderClosedError: after :meth:`close`.
        """
        return self._enqueue(self._channels[LOG_TOPIC], entry.time_ns, entry)

    def _enqueue(self, channel: _Channel, log_time_ns: int, record: Record | LogEntry) -> bool:
        """Queue ``record`` for ``channel`` unless the queue is full (then count a drop)."""
        if not 0 <= log_time_ns <= _MAX_LOG_TIME:
            raise RecordMismatchError(
                self.path, f"log time must be in 0..2**63-1 ns, got {log_time_ns}"
            )
        if self._closing:
            raise RecorderClosedError(self.path, "the recorder is closed; no more records")
        if len(self._queue) >= self._queue_size:
            with self._drop_lock:
                self._dropped += 1
            return False
        self._queue.append((channel, log_time_ns, record))
        return True

    def decode_frames(self, decoder: FrameDecoder | FrameDecoders) -> None:
        """Decode the frames written from now on with ``decoder`` and record what they give
        (``/can/pdo``, ``/log``; see the module docstring)."""
        self._decoder = decoder

    def write_some(self, limit: int = 2) -> int:
        """Write up to ``limit`` queued records in the caller's thread; never waits.

        For a control loop's idle time (waiting for feedback): records written there are not
        left for the writer thread, whose turns would otherwise take the GIL from the loop
        at a moment of the interpreter's choosing. Returns how many were written (0 when
        nothing is queued, the writer thread holds the file or the recorder is closing). A
        record that completes a chunk compresses and writes it here (the longest piece of
        work this call can do: one chunk of ``chunk_size`` bytes).
        """
        self._caller_seen = time.monotonic()
        if not self._queue or self._closing or self._error is not None:
            return 0
        if not self._write_lock.acquire(blocking=False):
            return 0
        try:
            if self._closing or self._error is not None:
                return 0  # close() came in between: the writer thread finishes the file
            return self._write_batch(limit)
        except Exception as err:
            self._error = RecordingWriteError(self.path, f"writing failed: {err}")
            self._stop.set()
            return 0
        finally:
            self._write_lock.release()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A metadata record to write when the recorder closes (before its own ``"recorder"``
        record), e.g. what the trial's run came to; the same name again replaces it.

        :raises ConfigError: for a malformed record or a name already written at the start.
        :raises RecorderClosedError: after :meth:`close`.
        """
        if self._closing:
            raise RecorderClosedError(self.path, "the recorder is closed; no more metadata")
        checked = _check_metadata(f"Recorder({self.path})", {name: data})
        if name in self._started_metadata:
            raise ConfigError(f"Recorder({self.path})", f"metadata[{name!r}]", "a new name")
        self._closing_metadata.update(checked)

    @property
    def stats(self) -> RecorderStats:
        """Records written, dropped, rejected and queued so far."""
        return RecorderStats(self._written, self._dropped, self._rejected, len(self._queue))

    @property
    def error(self) -> RecordingWriteError | None:
        """The failure that stopped the writer thread, if any (also raised by close)."""
        return self._error

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has begun."""
        return self._closing

    def close(self) -> None:
        """Write what is queued, finish the file (summary, index, footer) and join the thread.

        Idempotent; safe to call from several threads.

        :raises RecordingWriteError: if writing failed; the file then lacks its summary but
            its complete chunks are readable.
        """
        with self._close_lock:
            self._closing = True
            self._stop.set()
            self._thread.join()
            leftover = len(self._queue)
            if leftover:
                self._queue.clear()
                with self._drop_lock:
                    self._dropped += leftover
        if self._error is not None:
            raise self._error

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- the writer thread ----------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._write_until_stopped()
        except Exception as err:
            self._error = RecordingWriteError(self.path, f"writing failed: {err}")
        finally:
            self._finish()

    def _write_until_stopped(self) -> None:
        main = threading.main_thread()
        while True:
            if self._error is not None:
                return  # write_some failed: keep the chunks already written
            stopping = self._stop.is_set() or not main.is_alive()
            caller_writes = time.monotonic() - self._caller_seen < self._backlog_hold
            backlog = self._thread_backlog if caller_writes and not stopping else 0
            limit = min(_BATCH, len(self._queue) - backlog)
            with self._write_lock:
                count = self._write_batch(limit)
                opened = self._chunk_opened
                if opened is not None and time.monotonic() - opened >= self._max_chunk_age_s:
                    self._mcap.flush()  # type: ignore[no-untyped-call]
                    self._chunk_opened = None
            if count == _BATCH:
                time.sleep(0)  # let other threads have the GIL, then go on
                continue
            if self._stop.is_set() or not main.is_alive():
                if not self._queue:
                    return
                continue
            self._stop.wait(self._poll_s)

    def _write_batch(self, limit: int) -> int:
        """Write up to ``limit`` queued records; return how many were taken."""
        taken = 0
        while taken < limit:
            try:
                channel, log_time, record = self._queue.popleft()
            except IndexError:
                break
            taken += 1
            try:
                data = channel.encode(record)
            except (TypeError, ValueError, OverflowError) as err:
                self._rejected += 1
                if not self._first_rejection:
                    self._first_rejection = f"{channel.topic}: {err}"
                continue
            self._add(channel, log_time, data)
            if channel is self._frames and self._decoder is not None:
                derived = self._decoder.frame(log_time, record)  # type: ignore[arg-type]
                if derived is not None:
                    self._add_derived(derived)
        return taken

    def _add(self, channel: _Channel, log_time: int, data: bytes) -> None:
        writes = self._file.writes
        self._mcap.add_message(
            channel.channel_id, log_time, data, log_time, channel.written & 0xFFFF_FFFF
        )
        channel.written += 1
        self._written += 1
        if self._file.writes != writes:
            self._chunk_opened = None  # the chunk holding this message went out
        elif self._chunk_opened is None:
            self._chunk_opened = time.monotonic()
        if self._live is not None:
            try:
                self._live(channel.topic, log_time, data)
            except Exception as err:  # a live view is a by-product: it never costs the recording
                self._live, self._live_failure = None, f"{channel.topic}: {err}"

    def _add_derived(self, derived: list[Derived]) -> None:
        """What the frame decoder gave (its records are well formed by construction)."""
        for topic, log_time, record in derived:
            channel = self._channels[topic]
            self._add(channel, log_time, channel.encode(record))

    def _finish(self) -> None:
        """Finish the file (unless writing failed: then keep the chunks already written)."""
        with self._write_lock:
            self._finish_locked()

    def _finish_locked(self) -> None:
        try:
            if self._error is None:
                if self._decoder is not None:
                    self._add_derived(self._decoder.finish())
                for name, data in self._closing_metadata.items():
                    self._mcap.add_metadata(name, data)
                self._mcap.add_metadata(RECORDER_METADATA, self._summary_metadata())
                self._mcap.finish()  # type: ignore[no-untyped-call]
                os.fsync(self._file.fileno())
        except Exception as err:
            self._error = RecordingWriteError(self.path, f"finishing failed: {err}")
        finally:
            try:
                self._file.close()
            except OSError as err:
                if self._error is None:
                    self._error = RecordingWriteError(self.path, f"closing failed: {err}")

    def _summary_metadata(self) -> dict[str, str]:
        with self._drop_lock:
            dropped = self._dropped
        data = {
            "written": str(self._written),
            "dropped": str(dropped),
            "rejected": str(self._rejected),
            "started_unix_ns": str(self._started_ns),
            "closed_unix_ns": str(time.time_ns()),
        }
        for topic, channel in self._channels.items():
            data[f"written {topic}"] = str(channel.written)
        if self._first_rejection:
            data["first_rejection"] = self._first_rejection
        if self._live_failure:
            data["live_stopped"] = self._live_failure
        return data


def _check_options(
    source: str, chunk_size: int, queue_size: int, thread_backlog: int, compression: str
) -> None:
    for key, value in (("chunk_size", chunk_size), ("queue_size", queue_size)):
        check_integer(source, key, value, at_least=1, strict=True)
    check_integer(source, "thread_backlog", thread_backlog, at_least=0, at_most=queue_size - 1,
                  strict=True)  # fmt: skip
    if compression not in _COMPRESSION:
        raise ConfigError(source, "compression", f"one of {sorted(_COMPRESSION)}")


def _mismatch(topic: str, record: object) -> str:
    if topic == LOG_TOPIC:
        return f"topic {topic} takes LogEntry events through Recorder.log"
    spec = TOPICS.get(topic)
    if spec is None:
        return f"unknown topic {topic!r}; expected one of {sorted(TOPICS)}"
    return f"topic {topic} takes {spec.record_type.__name__} records, got {type(record).__name__}"


def _check_metadata(
    source: str, metadata: Mapping[str, Mapping[str, str]]
) -> dict[str, dict[str, str]]:
    checked: dict[str, dict[str, str]] = {}
    for name, data in metadata.items():
        if not isinstance(name, str) or not name:
            raise ConfigError(source, "metadata", f"names must be non-empty strings: {name!r}")
        if name == RECORDER_METADATA:
            raise ConfigError(source, f"metadata[{name!r}]", "a name other than 'recorder'")
        if not isinstance(data, Mapping):
            raise ConfigError(source, f"metadata[{name!r}]", "a map of strings to strings")
        for key, value in data.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise ConfigError(
                    source, f"metadata[{name!r}][{key!r}]", f"a string, got {value!r}"
                )
        checked[name] = dict(data)
    return checked


def _check_attachments(
    source: str, attachments: Sequence[tuple[str, bytes, str]]
) -> list[tuple[str, bytes, str]]:
    checked: list[tuple[str, bytes, str]] = []
    for index, item in enumerate(attachments):
        ok = isinstance(item, tuple) and len(item) == 3
        if ok:
            name, data, media_type = item
            ok = (
                isinstance(name, str)
                and bool(name)
                and isinstance(data, bytes | bytearray | memoryview)
                and isinstance(media_type, str)
            )
        if not ok:
            raise ConfigError(
                source, f"attachments[{index}]", "a (name, data bytes, media type) tuple"
            )
        checked.append((name, bytes(data), media_type))
    return checked
