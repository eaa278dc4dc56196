"""A recording cut short (a copy cut at many byte offsets, a recorder killed with SIGKILL)
reads back with ``truncated=True`` and at least every record of its complete chunks; files
that are not recordings give one-line errors."""

from __future__ import annotations

import math
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, Message
from mcap.stream_reader import breakup_chunk
from mcap.writer import Writer

import hil.recording.reader as reader_module
from hil.recording import (
    CYCLE_TOPIC,
    FRAMES_TOPIC,
    TRUTH_TOPIC,
    Record,
    Recorder,
    Recording,
    RecordingFormatError,
    RecordingNotFoundError,
    RecordingReadError,
    read_recording,
)
from kernel.errors import BenchError
from tests.test_recording_roundtrip import assert_table_holds, cycle_record, write_trial

REPO = Path(__file__).resolve().parents[1]


Given = dict[str, list[tuple[int, Record]]]
Finished = tuple[Path, Given, list[ChunkIndex]]


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Finished:
    """A finished recording with many small chunks, what went into it, and its chunk index."""
    path = tmp_path_factory.mktemp("rec") / "full.mcap"
    given = write_trial(path, n=400, chunk_size=2048)
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) > 10
    return path, given, chunks


def _cut(source: Path, target: Path, size: int) -> Recording:
    target.write_bytes(source.read_bytes()[:size])
    return read_recording(target)


def _messages_in(path: Path, chunks: list[ChunkIndex]) -> int:
    """Messages the given chunks hold, read with the mcap library from the finished file."""
    total = 0
    with open(path, "rb") as stream:
        for index in chunks:
            stream.seek(index.chunk_start_offset + 1 + 8)  # past opcode and record length
            chunk = Chunk.read(ReadDataStream(stream))
            total += sum(isinstance(r, Message) for r in breakup_chunk(chunk))
    return total


def _cut_offsets(path: Path, chunks: list[ChunkIndex]) -> list[int]:
    size = path.stat().st_size
    first = chunks[0].chunk_start_offset
    middle = chunks[len(chunks) // 2]
    middle_end = middle.chunk_start_offset + middle.chunk_length
    return [
        9,  # inside the header
        first - 3,  # inside the metadata and attachment before the first chunk
        first + 40,  # inside the first chunk
        middle.chunk_start_offset,  # just before a chunk
        middle.chunk_start_offset + middle.chunk_length // 2,  # inside it
        middle_end,  # right after it
        middle_end + 5,  # inside its message index
        chunks[-1].chunk_start_offset + chunks[-1].chunk_length + 1,
        size - 100,  # inside the summary
        size - 1,  # inside the closing magic
    ]


def test_file_cut_anywhere_reads_complete_chunks(finished: Finished, tmp_path: Path) -> None:
    path, given, chunks = finished
    for size in _cut_offsets(path, chunks):
        recording = _cut(path, tmp_path / "cut.mcap", size)
        assert recording.truncated, size
        assert "no summary or footer" in recording.problem and "\n" not in recording.problem
        complete = [c for c in chunks if c.chunk_start_offset + c.chunk_length <= size]
        got = len(recording.frames) + len(recording.cycles) + len(recording.truth)
        assert got >= _messages_in(path, complete), size
        # What was read is exactly the beginning of what was recorded, field by field.
        for topic, table in (
            (FRAMES_TOPIC, recording.frames),
            (CYCLE_TOPIC, recording.cycles),
            (TRUTH_TOPIC, recording.truth),
        ):
            assert_table_holds(table, given[topic][: len(table)])


def test_cut_inside_the_summary_keeps_every_record(finished: Finished, tmp_path: Path) -> None:
    path, given, _ = finished
    recording = _cut(path, tmp_path / "cut.mcap", path.stat().st_size - 100)
    assert recording.truncated
    for topic in (FRAMES_TOPIC, CYCLE_TOPIC, TRUTH_TOPIC):
        assert_table_holds(recording.table(topic), given[topic])
    assert "recorder" in recording.metadata and "trial" in recording.metadata
    assert recording.attachments[0].name == "trial.toml"


def test_corrupt_chunk_stops_reading_there(finished: Finished, tmp_path: Path) -> None:
    path, _, chunks = finished
    data = bytearray(path.read_bytes())
    broken = chunks[3]
    data[broken.chunk_start_offset + broken.chunk_length - 10] ^= 0xFF
    target = tmp_path / "flipped.mcap"
    target.write_bytes(bytes(data[: chunks[6].chunk_start_offset]))
    recording = read_recording(target)
    assert recording.truncated and "is broken" in recording.problem
    got = len(recording.frames) + len(recording.cycles) + len(recording.truth)
    assert got == _messages_in(path, chunks[:3])


def test_damaged_summary_is_not_trusted(finished: Finished, tmp_path: Path) -> None:
    """A finished file whose summary fails its CRC is read through from the start."""
    path, given, _ = finished
    data = bytearray(path.read_bytes())
    # Footer: opcode, length, summary start, summary offset start, CRC; then the magic.
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)
    assert 0 < summary_start < len(data) - 37
    data[summary_start + 10] ^= 0x5A
    target = tmp_path / "damaged.mcap"
    target.write_bytes(bytes(data))
    recording = read_recording(target)
    assert not recording.truncated and "summary fails its CRC" in recording.problem
    for topic in (FRAMES_TOPIC, CYCLE_TOPIC, TRUTH_TOPIC):
        assert_table_holds(recording.table(topic), given[topic])


def test_chunks_reach_the_file_while_recording(tmp_path: Path) -> None:
    """A few records, then nothing: the chunk is written after max_chunk_age_s, so another
    reader sees them while the recorder is still open (what a SIGKILL would leave)."""
    path = tmp_path / "live.mcap"
    with Recorder(path, metadata={"trial": {"name": "live"}}, max_chunk_age_s=0.02) as rec:
        for k in range(10):
            rec.record(CYCLE_TOPIC, k, cycle_record(k))
        deadline = time.monotonic() + 20.0
        while True:
            live = read_recording(path)
            if len(live.cycles) == 10 or time.monotonic() > deadline:
                break
            time.sleep(0.01)
        assert live.truncated and live.cycles["cycle"].tolist() == list(range(10))
        assert live.metadata == {"trial": {"name": "live"}}
    assert not read_recording(path).truncated


_CHILD = textwrap.dedent(
    """
    import math, sys, time
    from hil.recording import CYCLE_TOPIC, ControllerCycle, Recorder

    def cycles(rec, stop=None):
        k = 0
        while k != stop:
            t = k * 1e-3
            rec.record(CYCLE_TOPIC, k * 1_000_000, ControllerCycle(
                cycle=k, t=t, ref_position=math.sin(t), ref_velocity=math.cos(t),
                ref_acceleration=0.0, position=0.0, velocity=0.0, error=t, velocity_error=0.0,
                u_inertia=0.0, u_friction=0.0, u_feedback=0.0, u_extra=0.0, u_total=0.0,
                u_sent=float(k), fresh=True))
            k += 1
            if k == 3000:
                print("recording", flush=True)
            if k % 50 == 0:
                time.sleep(0.001)

    path, mode = sys.argv[1], sys.argv[2]
    metadata = {"trial": {"name": mode}}
    if mode == "kill":  # recorded until SIGKILL
        cycles(Recorder(path, metadata=metadata, chunk_size=8192))
    elif mode == "interrupt":  # recorded in a with block until Ctrl-C
        with Recorder(path, metadata=metadata) as rec:
            cycles(rec)
    elif mode == "forget":  # the script ends without closing the recorder
        rec = Recorder(path, metadata=metadata)
        cycles(rec, stop=3500)
    """
)


@contextmanager
def _child(path: Path, mode: str) -> Iterator[subprocess.Popen[str]]:
    """A Python process recording to ``path`` (see ``_CHILD``), killed if still running."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(path), mode],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
        cwd=REPO,
    )
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "recording"
        yield child
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        if child.stdout is not None:
            child.stdout.close()


def _assert_cycles_intact(recording: Recording) -> None:
    """Cycles in order, each with the values the child computed from its index."""
    cycles = recording.cycles
    indices = cycles["cycle"]
    assert (indices[1:] > indices[:-1]).all()  # in order; gaps only where a record was dropped
    for k, t, ref, torque in zip(
        indices.tolist(),
        cycles["t"].tolist(),
        cycles["ref_position"].tolist(),
        cycles["u_sent"].tolist(),
        strict=True,
    ):
        assert t == k * 1e-3 and ref == math.sin(k * 1e-3) and torque == float(k)


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_recorder_killed_with_sigkill_leaves_a_readable_file(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    with _child(path, "kill") as child:
        deadline = time.monotonic() + 20.0
        while path.stat().st_size < 60_000 and time.monotonic() < deadline:
            time.sleep(0.01)  # wait for a good number of chunks to be on disk
        child.send_signal(signal.SIGKILL)
        assert child.wait(timeout=20.0) == -signal.SIGKILL
    recording = read_recording(path)
    assert recording.truncated and "no summary or footer" in recording.problem
    assert recording.metadata == {"trial": {"name": "kill"}}  # no final "recorder" record
    assert len(recording.cycles) >= 1000
    _assert_cycles_intact(recording)


def test_ctrl_c_in_a_with_block_leaves_a_finished_file(tmp_path: Path) -> None:
    path = tmp_path / "interrupted.mcap"
    with _child(path, "interrupt") as child:
        child.send_signal(signal.SIGINT)
        assert child.wait(timeout=20.0) != 0  # KeyboardInterrupt ended it
    recording = read_recording(path)
    assert not recording.truncated and recording.problem == ""
    assert int(recording.metadata["recorder"]["written"]) == len(recording.cycles) >= 3000
    _assert_cycles_intact(recording)


def test_script_that_forgets_close_still_leaves_a_finished_file(tmp_path: Path) -> None:
    path = tmp_path / "forgotten.mcap"
    with _child(path, "forget") as child:
        assert child.wait(timeout=20.0) == 0
    recording = read_recording(path)
    assert not recording.truncated and recording.problem == ""
    stats = recording.metadata["recorder"]
    assert int(stats["written"]) + int(stats["dropped"]) == 3500
    assert int(stats["written"]) == len(recording.cycles)
    _assert_cycles_intact(recording)


# -- files that are not recordings ------------------------------------------------------------


def _one_line(err: BenchError, path: Path) -> None:
    text = str(err)
    assert "\n" not in text and str(path) in text


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.mcap"
    with pytest.raises(RecordingNotFoundError) as caught:
        read_recording(path)
    assert isinstance(caught.value, FileNotFoundError)
    _one_line(caught.value, path)


def test_directory(tmp_path: Path) -> None:
    with pytest.raises(RecordingReadError) as caught:
        read_recording(tmp_path)
    assert isinstance(caught.value, OSError) and "directory" in str(caught.value)
    _one_line(caught.value, tmp_path)


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"", "empty"),
        (b"name,value\n1,2\n" * 10, "not an MCAP file"),
        (b"\x89MCA", "cut inside the MCAP magic"),
    ],
)
def test_not_a_recording(tmp_path: Path, content: bytes, words: str) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(RecordingFormatError) as caught:
        read_recording(path)
    assert isinstance(caught.value, ValueError) and words in str(caught.value)
    _one_line(caught.value, path)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root reads any file")
def test_unreadable_file(tmp_path: Path) -> None:
    path = tmp_path / "locked.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    path.chmod(0)
    try:
        with pytest.raises(RecordingReadError) as caught:
            read_recording(path)
        _one_line(caught.value, path)
    finally:
        path.chmod(0o600)


def test_read_permission_error_is_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """As root chmod 0 does not stop reading, so here the permission error is simulated."""
    path = tmp_path / "locked.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")

    def refuse(file: object, mode: str = "r") -> object:
        raise PermissionError(13, "Permission denied", str(file))

    monkeypatch.setattr(reader_module, "open", refuse, raising=False)
    with pytest.raises(RecordingReadError) as caught:
        read_recording(path)
    assert isinstance(caught.value, OSError) and "Permission denied" in str(caught.value)
    _one_line(caught.value, path)


@pytest.mark.parametrize(
    ("data", "words"),
    [(b"{not json", "is not JSON"), (b'{"cycle": 1}', "has no field 't'"), (b"[1]", "object")],
)
def test_messages_that_do_not_fit_the_schema(tmp_path: Path, data: bytes, words: str) -> None:
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("x", "jsonschema", b"{}")
        channel = writer.register_channel(CYCLE_TOPIC, "json", schema)
        writer.add_message(channel, 1, data, 1)
        writer.finish()
    with pytest.raises(RecordingFormatError) as caught:
        read_recording(path)
    assert words in str(caught.value) and CYCLE_TOPIC in str(caught.value)
    _one_line(caught.value, path)
