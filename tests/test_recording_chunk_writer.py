"""ChunkWriter writes the bytes mcap's own Writer writes, and its files read back."""

from __future__ import annotations

import io
import random
import struct

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from hil.recording.chunk_writer import ChunkWriter


def _write(writer_class: type[Writer], compression: CompressionType, chunk_size: int) -> bytes:
    """Three channels, out-of-order log times, payloads of 0..300 bytes, several chunks."""
    out = io.BytesIO()
    writer = writer_class(out, chunk_size=chunk_size, compression=compression)
    writer.start(profile="", library="test")
    schema = writer.register_schema("s", "jsonschema", b"{}")
    channels = [writer.register_channel(f"/t{i}", "json", schema) for i in range(3)]
    rng = random.Random(7)
    for k in range(3000):
        log_time = max(0, 1_000_000 * k + rng.randint(-3_000_000, 3_000_000))  # not in order
        data = bytes(rng.randrange(256) for _ in range(rng.randint(0, 300)))
        channel = channels[rng.randrange(3)]
        writer.add_message(channel, log_time, data, log_time + 5, sequence=k)
    writer.finish()
    return out.getvalue()


@pytest.mark.parametrize("compression", [CompressionType.NONE, CompressionType.ZSTD])
@pytest.mark.parametrize("chunk_size", [4096, 256 * 1024])
def test_the_file_is_byte_for_byte_the_library_writers(
    compression: CompressionType, chunk_size: int
) -> None:
    reference = _write(Writer, compression, chunk_size)
    fast = _write(ChunkWriter, compression, chunk_size)
    assert len(fast) == len(reference)
    assert fast == reference


def test_messages_read_back_in_order_with_their_times() -> None:
    data = _write(ChunkWriter, CompressionType.ZSTD, 4096)
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 3000
    assert len(summary.chunk_indexes) > 100  # the small chunks really were cut
    messages = [m for _, _, m in reader.iter_messages(log_time_order=False)]
    assert sorted(m.sequence for m in messages) == list(range(3000))
    assert all(m.publish_time == m.log_time + 5 for m in messages)


def test_unchunked_files_are_refused() -> None:
    with pytest.raises(ValueError, match="chunked"):
        ChunkWriter(io.BytesIO(), use_chunking=False)


def test_the_fast_path_is_taken_with_the_installed_mcap() -> None:
    """If this fails, the installed mcap's Writer changed inside: recordings stay right (the
    library's add_message is used) but cost about 3x as much a message; adapt ChunkWriter
    to it, or bound mcap in pyproject.toml below that version."""
    assert ChunkWriter(io.BytesIO()).fast


def test_a_value_out_of_range_changes_nothing() -> None:
    out = io.BytesIO()
    writer = ChunkWriter(out, chunk_size=4096, compression=CompressionType.NONE)
    writer.start(profile="", library="test")
    channel = writer.register_channel("/t", "json", writer.register_schema("s", "j", b"{}"))
    with pytest.raises(struct.error):
        writer.add_message(channel, -1, b"x", 0)  # log time must be unsigned
    writer.add_message(channel, 5, b"x", 5)
    writer.finish()
    summary = make_reader(io.BytesIO(out.getvalue())).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 1
    assert summary.statistics.message_start_time == 5
