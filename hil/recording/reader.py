"""Read a trial recording back: the record topics as columns of numpy arrays, the log topic
as its events, the metadata and the attachments, also from a file that was cut short.

A finished file (footer and MCAP magic at its end) is read through its summary with the
seeking reader (:func:`mcap.reader.make_reader`). A file without them (the recorder was killed,
the disk filled up, the copy was cut) is read sequentially from the start with
:class:`mcap.stream_reader.StreamReader`, chunk by chunk with their CRCs checked, keeping
every record up to the first one that is incomplete or broken; the result then has
``truncated=True`` and ``problem`` says where reading stopped. Messages are kept in the order
of the file, which is the order they were given to :meth:`~hil.recording.writer.Recorder.record`
(per topic, normally that of their log times).

Columns (see :mod:`hil.recording.schemas` for the fields of each topic): every field of the
topic's records plus ``log_time_ns`` (int64, ns). ``integer`` fields are int64 (the frames'
``cycle`` holds :data:`NO_CYCLE` where the record had null); ``number`` fields are float64 with
NaN where the record had null; ``boolean`` fields are bool; ``data`` is an object array of
``bytes``; ``direction`` holds ``"tx"``/``"rx"`` and ``pattern`` its labels (choice fields, their
strings). A field that recordings made before it lack (:attr:`TopicSpec.added`) reads as null
(NaN), a choice field as ``""``. A recording made before the ``/can/pdo`` and ``/log`` topics
has an empty PDO table and no events.
"""

from __future__ import annotations

import json
import operator
import os
import struct
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Final, Literal

import numpy as np
from mcap.exceptions import EndOfFile, McapError, RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from numpy.typing import NDArray

from hil.recording.errors import (
    RecordingFormatError,
    RecordingNotFoundError,
    RecordingReadError,
)
from hil.recording.log_topic import LOG_TOPIC, LogEntry, log_from_json
from hil.recording.schemas import (
    CYCLE_TOPIC,
    FRAMES_TOPIC,
    MESSAGE_ENCODING,
    PDO_TOPIC,
    TOPICS,
    TRUTH_TOPIC,
    FieldSpec,
    Kind,
    TopicSpec,
)
from hil.recording.writer import RECORDER_METADATA

__all__ = [
    "LOG_TIME",
    "NO_CYCLE",
    "RecordedAttachment",
    "Recording",
    "Table",
    "read_recording",
]

#: Column holding each message's log time, int64 ns.
LOG_TIME: Final = "log_time_ns"
#: Value of an int column where the record had null (the frames' ``cycle``).
NO_CYCLE: Final = -1

_MAGIC: Final = b"\x89MCAP0\r\n"
_PROGRESS_EVERY: Final = 1 << 16
"""Messages between two calls of a read's progress callback."""
ReadProgress = Callable[[float], None]
"""Told the fraction of a recording read so far (0..1)."""
_FOOTER_LENGTH: Final = 8 + 8 + 4  # summary start, summary offset start, summary CRC
_FOOTER_RECORD: Final = 1 + 8 + _FOOTER_LENGTH

# What the mcap library and the decompressors raise on bytes that are not a valid record.
_BROKEN: tuple[type[Exception], ...] = (
    McapError,
    struct.error,
    ValueError,
    KeyError,
    IndexError,
    EOFError,
    RuntimeError,
    OverflowError,
    MemoryError,  # a corrupt length can ask for more bytes than exist
)
try:
    import zstandard

    _BROKEN = (*_BROKEN, zstandard.ZstdError)
except ImportError:  # pragma: no cover - zstandard comes with mcap
    pass


@dataclass(frozen=True)
class Table:
    """One topic's messages as columns of equal length.

    :param topic: the MCAP topic.
    :param columns: ``log_time_ns`` and one array per field (see the module docstring).
    """

    topic: str
    columns: Mapping[str, NDArray[Any]]

    def __len__(self) -> int:
        return len(self.columns[LOG_TIME])

    def __getitem__(self, name: str) -> NDArray[Any]:
        return self.columns[name]

    def __contains__(self, name: object) -> bool:
        return name in self.columns

    @property
    def names(self) -> tuple[str, ...]:
        """The column names: ``log_time_ns``, then the fields in schema order."""
        return tuple(self.columns)

    def row(self, index: int) -> dict[str, Any]:
        """Message ``index`` as a dict of Python values (NaN, not None, for null floats)."""
        row: dict[str, Any] = {}
        for name, column in self.columns.items():
            value = column[index]
            row[name] = value.item() if isinstance(value, np.generic) else value
        return row


@dataclass(frozen=True)
class RecordedAttachment:
    """A file embedded in the recording.

    :param name: e.g. ``"trial.toml"``.
    :param media_type: e.g. ``"application/toml"``.
    :param data: the file's bytes.
    :param log_time_ns: when it was recorded, ns since the Unix epoch.
    """

    name: str
    media_type: str
    data: bytes
    log_time_ns: int


@dataclass(frozen=True)
class Recording:
    """A recording as read back.

    :param path: the file.
    :param frames: ``/can/frames``.
    :param cycles: ``/controller/cycle``.
    :param truth: ``/drive/truth``.
    :param metadata: metadata records by name (``"trial"``, ..., and ``"recorder"`` in a
        finished file: records written/dropped/rejected).
    :param attachments: embedded files, in file order.
    :param truncated: the file ends without its summary and footer, or before them in a
        broken record; the tables hold every record before that point.
    :param problem: what was wrong with the file, one line; empty if nothing.
    :param library: the writer named in the MCAP header.
    :param other_topics: messages of topics this bench does not know, counted by topic.
    :param pdo: ``/can/pdo``, the decoded PDO signals (empty without frames).
    :param log: the ``/log`` events, in file order.
    """

    path: Path
    frames: Table
    cycles: Table
    truth: Table
    metadata: Mapping[str, Mapping[str, str]]
    attachments: tuple[RecordedAttachment, ...]
    truncated: bool
    problem: str
    library: str = ""
    other_topics: Mapping[str, int] = field(default_factory=dict)
    pdo: Table = field(default_factory=lambda: TopicBuilder(Path(), TOPICS[PDO_TOPIC]).table())
    log: tuple[LogEntry, ...] = ()

    def table(self, topic: str) -> Table:
        """The table of ``topic`` (one of :data:`hil.recording.schemas.TOPICS`)."""
        tables = {FRAMES_TOPIC: self.frames, CYCLE_TOPIC: self.cycles, TRUTH_TOPIC: self.truth}
        return tables[topic] if topic in tables else {PDO_TOPIC: self.pdo}[topic]

    def time_span_ns(self) -> tuple[int, int] | None:
        """First and last log time over all three topics, ns; None without messages."""
        times = [t[LOG_TIME] for t in (self.frames, self.cycles, self.truth) if len(t)]
        if not times:
            return None
        return min(int(t.min()) for t in times), max(int(t.max()) for t in times)


def read_recording(path: Path | str, progress: ReadProgress | None = None) -> Recording:
    """Read a recording made by :class:`~hil.recording.writer.Recorder`.

    :param path: the ``.mcap`` file.
    :param progress: called now and then with the fraction read so far (0..1).
    :returns: the recording; ``truncated`` is True for a file that was cut short.
    :raises RecordingNotFoundError: if there is no such file.
    :raises RecordingReadError: if it is a directory or cannot be read.
    :raises RecordingFormatError: if it is empty, not MCAP (wrong magic), or holds messages
        that do not fit this bench's schemas.
    """
    path = Path(path)
    try:
        with open(path, "rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            _check_start(path, stream, size)
            footer = _footer_state(stream, size)
            if footer == "ok":
                try:
                    return _read_indexed(path, stream, progress)
                except RecordingFormatError:
                    raise
                except _BROKEN as err:
                    # The end looks finished but the summary does not hold: read it through.
                    return _read_sequential(
                        path, stream, size, f"summary unusable ({_describe(err)})", progress
                    )
            if footer == "bad summary":
                return _read_sequential(path, stream, size, "summary fails its CRC", progress)
            return _read_sequential(path, stream, size, "", progress)
    except FileNotFoundError as err:
        raise RecordingNotFoundError(path, "no such file; expected an MCAP recording") from err
    except IsADirectoryError as err:
        raise RecordingReadError(path, "is a directory; expected an MCAP recording file") from err
    except RecordingFormatError:
        raise
    except OSError as err:
        raise RecordingReadError(
            path, f"cannot be read ({err.strerror or err}); expected an MCAP recording"
        ) from err


def _check_start(path: Path, stream: IO[bytes], size: int) -> None:
    if size == 0:
        raise RecordingFormatError(path, "is empty (0 bytes); expected an MCAP recording")
    start = stream.read(len(_MAGIC))
    if start != _MAGIC[: len(start)]:
        raise RecordingFormatError(
            path, f"is not an MCAP file: starts with {start!r}, expected the magic {_MAGIC!r}"
        )
    if len(start) < len(_MAGIC):
        raise RecordingFormatError(
            path, f"is cut inside the MCAP magic ({size} bytes); expected an MCAP recording"
        )


def _footer_state(stream: IO[bytes], size: int) -> Literal["ok", "none", "bad summary"]:
    """Whether the file ends with a footer and the closing magic, and its summary's CRC holds.

    The summary is checked before the seeking reader trusts its offsets.
    """
    tail = _FOOTER_RECORD + len(_MAGIC)
    if size < len(_MAGIC) + tail:
        return "none"
    stream.seek(size - tail)
    data = stream.read(tail)
    opcode, length, summary_start, _offsets_start, summary_crc = struct.unpack_from("<BQQQI", data)
    if data[-len(_MAGIC) :] != _MAGIC or opcode != Opcode.FOOTER or length != _FOOTER_LENGTH:
        return "none"
    footer_start = size - tail
    if summary_crc == 0:
        return "ok"
    if not (summary_start == 0 or len(_MAGIC) <= summary_start <= footer_start):
        return "bad summary"
    stream.seek(summary_start or footer_start)
    summary = stream.read(footer_start - (summary_start or footer_start))
    crc = zlib.crc32(data[: 1 + 8 + 8 + 8], zlib.crc32(summary))
    return "ok" if crc == summary_crc else "bad summary"


class _Collector:
    """Gathers messages, metadata and attachments while the file is read; tells ``progress``
    the fraction ``done()`` returns every :data:`_PROGRESS_EVERY` messages."""

    def __init__(
        self, path: Path, progress: ReadProgress | None = None, done: Callable[[], float] = float
    ) -> None:
        self.path = path
        self._progress = progress
        self._done = done
        self.builders = {topic: TopicBuilder(path, spec) for topic, spec in TOPICS.items()}
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: list[RecordedAttachment] = []
        self.other_topics: dict[str, int] = {}
        self.log: list[LogEntry] = []
        self.library = ""
        self.messages = 0

    def add_message(self, channel: Channel, message: Message) -> None:
        self.messages += 1
        if self._progress is not None and self.messages % _PROGRESS_EVERY == 0:
            self._progress(min(1.0, self._done()))
        builder = self.builders.get(channel.topic)
        if builder is None and channel.topic == LOG_TOPIC:
            self._add_log(message)
            return
        if builder is None:
            self.other_topics[channel.topic] = self.other_topics.get(channel.topic, 0) + 1
            return
        if channel.message_encoding != MESSAGE_ENCODING:
            raise RecordingFormatError(
                self.path,
                f"topic {channel.topic} has message encoding {channel.message_encoding!r};"
                f" expected {MESSAGE_ENCODING!r}",
            )
        builder.add(message.log_time, message.data)

    def _add_log(self, message: Message) -> None:
        try:
            self.log.append(log_from_json(json.loads(message.data)))
        except (ValueError, KeyError, TypeError, AttributeError) as err:
            raise RecordingFormatError(
                self.path, f"{LOG_TOPIC}: message {len(self.log)} is no foxglove.Log ({err})"
            ) from err

    def add_metadata(self, record: Metadata) -> None:
        self.metadata[record.name] = dict(record.metadata)

    def add_attachment(self, record: Attachment) -> None:
        self.attachments.append(
            RecordedAttachment(record.name, record.media_type, bytes(record.data), record.log_time)
        )

    def result(self, truncated: bool, problem: str) -> Recording:
        tables = {topic: builder.table() for topic, builder in self.builders.items()}
        return Recording(
            path=self.path,
            frames=tables[FRAMES_TOPIC],
            cycles=tables[CYCLE_TOPIC],
            truth=tables[TRUTH_TOPIC],
            metadata=self.metadata,
            attachments=tuple(self.attachments),
            truncated=truncated,
            problem=problem,
            library=self.library,
            other_topics=self.other_topics,
            pdo=tables[PDO_TOPIC],
            log=tuple(self.log),
        )


def _read_indexed(path: Path, stream: IO[bytes], progress: ReadProgress | None) -> Recording:
    """Read a finished file through its summary."""
    stream.seek(0)
    reader = make_reader(stream)
    summary = reader.get_summary()
    if summary is None:
        raise McapError("the footer points to no summary")
    total = summary.statistics.message_count if summary.statistics is not None else 0
    collector = _Collector(path, progress, lambda: collector.messages / total if total else 0.0)
    collector.library = reader.get_header().library
    for _schema, channel, message in reader.iter_messages(log_time_order=False):
        collector.add_message(channel, message)
    for metadata in reader.iter_metadata():
        collector.add_metadata(metadata)
    for attachment in reader.iter_attachments():
        collector.add_attachment(attachment)
    problem = ""
    stats = summary.statistics
    if stats is not None and stats.message_count != collector.messages:
        problem = (
            f"the summary counts {stats.message_count} messages, the chunks hold"
            f" {collector.messages}"
        )
    if RECORDER_METADATA not in collector.metadata:
        problem = problem or "no 'recorder' metadata record (not written by Recorder?)"
    return collector.result(truncated=False, problem=problem)


def _read_sequential(
    path: Path, stream: IO[bytes], size: int, why: str, progress: ReadProgress | None
) -> Recording:
    """Read the file record by record from the start, up to the first broken record."""
    stream.seek(0)
    collector = _Collector(path, progress, lambda: stream.tell() / size)
    schemas: set[int] = set()
    channels: dict[int, Channel] = {}
    reader = StreamReader(stream, emit_chunks=True, record_size_limit=size)
    good_end = len(_MAGIC)
    footer = False

    def handle(record: object) -> None:
        if isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                raise McapError(f"message on channel {record.channel_id} before its channel")
            collector.add_message(channel, record)
        elif isinstance(record, Channel):
            if record.schema_id and record.schema_id not in schemas:
                raise McapError(f"channel {record.topic} before its schema {record.schema_id}")
            channels[record.id] = record
        elif isinstance(record, Schema):
            schemas.add(record.id)
        elif isinstance(record, Metadata):
            collector.add_metadata(record)
        elif isinstance(record, Attachment):
            collector.add_attachment(record)
        elif isinstance(record, Header):
            collector.library = record.library

    records: Iterator[object] = iter(reader.records)
    try:
        for record in records:
            if isinstance(record, Chunk):
                # All or nothing: the CRC is checked before any message is taken.
                for inner in breakup_chunk(record, validate_crc=True):
                    handle(inner)
            else:
                handle(record)
            good_end = stream.tell()
            if isinstance(record, Footer):
                footer = True
    except RecordingFormatError:
        raise
    except _BROKEN as err:
        if isinstance(err, EndOfFile | struct.error | RecordLengthLimitExceeded):
            what = "is cut off"
        else:
            what = f"is broken ({_describe(err)})"
        cut = f"read every record up to byte {good_end} of {size}, the next {what}"
        problem = (
            f"{why}; {cut}"
            if why
            else f"no summary or footer (the writer was stopped or the file was cut): {cut}"
        )
        return collector.result(truncated=True, problem=problem)
    if not footer:  # pragma: no cover - the stream reader stops only at the footer
        return collector.result(truncated=True, problem=why or "no footer")
    return collector.result(truncated=False, problem=why)


def _describe(err: Exception) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0]}" if text else type(err).__name__


class TopicBuilder:
    """Collects one topic's JSON messages and turns them into typed columns (also a recording
    held in memory: :mod:`hil.recording.in_memory`)."""

    def __init__(self, path: Path, spec: TopicSpec) -> None:
        self.path = path
        self.spec = spec
        self.log_times: list[int] = []
        self.values: dict[str, list[Any]] = {f.name: [] for f in spec.fields}
        names = [f.name for f in spec.fields]
        self._columns = [self.values[name] for name in names]
        getter = operator.itemgetter(*names)
        self._get_fields: Callable[[dict[str, Any]], tuple[Any, ...]] = (
            getter if len(names) > 1 else lambda obj: (getter(obj),)
        )
        # older recordings lack them: null, and "" for a choice
        added = [f for f in spec.fields if f.name in spec.added]
        self._added = {f.name: "" if f.kind is Kind.CHOICE else None for f in added}

    def add(self, log_time: int, data: bytes) -> None:
        try:
            obj = json.loads(data)
        except ValueError as err:
            raise self._error(f"message {len(self.log_times)} is not JSON ({err})") from err
        if not isinstance(obj, dict):
            raise self._error(f"message {len(self.log_times)} is not a JSON object")
        self.add_object(log_time, obj)

    def add_row(self, log_time: int, row: tuple[Any, ...]) -> None:
        """One message as its field values in schema order, as the record holds them (floats
        may be NaN, ``data`` bytes, choices their enum members)."""
        for column, value in zip(self._columns, row, strict=True):
            column.append(value)
        self.log_times.append(log_time)

    def add_object(self, log_time: int, obj: dict[str, Any]) -> None:
        """One message as its JSON object."""
        for name, null in self._added.items():
            obj.setdefault(name, null)
        try:
            row = self._get_fields(obj)
        except KeyError as err:
            raise self._error(
                f"message {len(self.log_times)} has no field {err.args[0]!r}"
            ) from err
        for column, value in zip(self._columns, row, strict=True):
            column.append(value)
        self.log_times.append(log_time)

    def _error(self, what: str) -> RecordingFormatError:
        return RecordingFormatError(
            self.path, f"{self.spec.topic}: {what}; expected a {self.spec.schema_name} object"
        )

    def table(self) -> Table:
        try:
            times = np.array(self.log_times, dtype=np.int64)
        except OverflowError as err:
            raise self._error("a log time is beyond 2**63 ns") from err
        columns: dict[str, NDArray[Any]] = {LOG_TIME: times}
        for spec in self.spec.fields:
            columns[spec.name] = self._column(spec, self.values[spec.name])
        return Table(self.spec.topic, columns)

    def _column(self, spec: FieldSpec, values: list[Any]) -> NDArray[Any]:
        types = set(map(type, values))
        kind = spec.kind
        try:
            if kind is Kind.INT and types <= {int}:
                return np.array(values, dtype=np.int64)
            if kind is Kind.OPTIONAL_INT and types <= {int, type(None)}:
                return np.array([NO_CYCLE if v is None else v for v in values], dtype=np.int64)
            if kind is Kind.FLOAT and types <= {int, float, type(None)}:
                return np.array(values, dtype=np.float64)  # None -> NaN
            if kind is Kind.BOOL and types <= {bool}:
                return np.array(values, dtype=np.bool_)
            if kind is Kind.HEX and types <= {str, bytes}:
                column = np.empty(len(values), dtype=object)
                column[:] = [v if isinstance(v, bytes) else bytes.fromhex(v) for v in values]
                return column
            if (
                kind is Kind.CHOICE
                and all(issubclass(t, str) for t in types)
                and set(values) <= set(spec.choices)
            ):
                values = [str(v) for v in values]
                longest = max(map(len, spec.choices))
                return np.array(values, dtype=f"<U{longest}")
        except (ValueError, OverflowError) as err:
            raise self._field_error(spec) from err
        raise self._field_error(spec)

    def _field_error(self, spec: FieldSpec) -> RecordingFormatError:
        return RecordingFormatError(
            self.path,
            f"{self.spec.topic}: field {spec.name!r} holds values that are not {spec.kind.value}",
        )
