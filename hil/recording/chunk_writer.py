"""mcap's chunked :class:`~mcap.writer.Writer` with a cheaper ``add_message``.

A lockstep trial records five messages a cycle in the waits of its loop, so the cost of one
message decides how much of the recording fits there. The library's ``add_message`` builds a
``Message`` record object and writes it field by field; :class:`ChunkWriter` appends the same
record to the open chunk in one ``struct`` pack and keeps the same statistics, chunk bounds and
message index; the index of a finished chunk is packed at once too (the library packs it entry
by entry). What that saves is measured by ``bench/bench_recording.py``. The
file is byte for byte the library's (``tests/test_recording_chunk_writer.py`` compares them);
everything else (chunks, compression, summary, footer) is the library's own code.

It reaches the writer's private chunk builder and statistics, so it is tied to the mcap
versions that test passes with (``pyproject.toml`` bounds them); on a Writer without them it
falls back to the library's ``add_message`` (same file, slower), and a test says so.
"""

from __future__ import annotations

import struct
from typing import Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import Writer

_MESSAGE_OPCODE = 0x05
_MESSAGE_HEADER = struct.Struct("<BQHIQQ")
"""opcode, record length, channel id, sequence, log time, publish time (MCAP Message)."""
_MESSAGE_FIELDS = _MESSAGE_HEADER.size - 9  # record length excludes opcode and length


class _MessageIndex(MessageIndex):
    """mcap's MessageIndex, its entries packed at once (the library packs each field)."""

    def write(self, stream: RecordBuilder) -> None:
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 16)
        flat = [value for entry in self.records for value in entry]
        stream.write(struct.pack(f"<{len(flat)}Q", *flat))
        stream.finish_record()  # type: ignore[no-untyped-call]


class ChunkWriter(Writer):
    """An mcap ``Writer`` (chunking on) whose ``add_message`` appends records directly.

    ``fast``: False when this mcap version's Writer lacks what the fast path needs (the
    library's own ``add_message`` is used then)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        try:
            self._chunk = self._private("chunk_builder")
            self._statistics = self._private("statistics")
            self._chunk_size: int = self._private("chunk_size")
            self._finalize_chunk = self._private("finalize_chunk")
        except AttributeError:
            self.fast = False
            return
        if self._chunk is None:
            raise ValueError("ChunkWriter writes chunked files only")
        self.fast = hasattr(getattr(self._chunk, "record_writer", None), "_buffer")

    def _private(self, name: str) -> Any:
        """The library Writer's private attribute ``__name``."""
        return getattr(self, f"_Writer__{name}")

    def add_message(
        self,
        channel_id: int,
        log_time: int,
        data: bytes,
        publish_time: int,
        sequence: int = 0,
    ) -> None:
        """Add one message to the open chunk (times in ns, as the library's method)."""
        if not self.fast:
            super().add_message(channel_id, log_time, data, publish_time, sequence)
            return
        header = _MESSAGE_HEADER.pack(  # first: a value out of range changes nothing
            _MESSAGE_OPCODE,
            _MESSAGE_FIELDS + len(data),
            channel_id,
            sequence,
            log_time,
            publish_time,
        )
        stats = self._statistics
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        chunk = self._chunk
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = _MessageIndex(channel_id, [])
        buffer = chunk.record_writer._buffer
        index.records.append((log_time, buffer.tell()))
        chunk.num_messages += 1
        buffer.write(header)
        buffer.write(data)
        if buffer.tell() > self._chunk_size:
            self._finalize_chunk()
