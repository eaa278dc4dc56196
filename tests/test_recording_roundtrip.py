"""Recorder -> file -> read_recording: every record comes back; the file is always finished;
overwriting is refused; record() never waits."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

import hil.recording.writer as writer_module
from hil.recording import (
    CYCLE_TOPIC,
    FRAMES_TOPIC,
    LOG_TIME,
    NO_CYCLE,
    TOPICS,
    TRUTH_TOPIC,
    CanFrame,
    ControllerCycle,
    Direction,
    DriveTruth,
    Record,
    Recorder,
    RecorderClosedError,
    RecordingExistsError,
    RecordMismatchError,
    Table,
    read_recording,
)
from kernel.errors import BenchError, ConfigError

TOML = b'name = "sine"\nduration_s = 1.0\n'
METADATA = {"trial": {"name": "sine", "seed": "3"}, "plant": {"preset": "hapticmaster-z"}}


def cycle_record(k: int, **changes: Any) -> ControllerCycle:
    """A controller cycle whose values are functions of k (so a record checks itself)."""
    t = k * 1e-3
    values: dict[str, Any] = {
        "cycle": k,
        "t": t,
        "ref_position": 0.01 * math.sin(t),
        "ref_velocity": 0.01 * math.cos(t),
        "ref_acceleration": -0.01 * math.sin(t),
        "pattern": ("", "P2N", "N2P", "P2P", "N2N")[k % 5],
        "position": 0.01 * math.sin(t) - 1e-6,
        "velocity": 0.0,
        "error": 1e-6 * math.sin(7 * t),
        "velocity_error": 1e-5,
        "u_inertia": 1.0,
        "u_friction": -2.5,
        "u_feedback": 3.25,
        "u_extra": 0.0,
        "u_total": 1.75,
        "u_sent": 0.125 * k,
        "fresh": k % 5 != 0,
        "slack": math.nan,
    }
    values.update(changes)
    return ControllerCycle(**values)


def truth_record(k: int, **changes: Any) -> DriveTruth:
    values: dict[str, Any] = {
        "cycle": k,
        "t": k * 1e-3,
        "motor_position": k * 1e-6,
        "motor_velocity": 1e-3,
        "load_position": k * 1e-6 - 1e-9,
        "load_velocity": 1e-3,
        "friction_force": -12.5,
        "applied_force": 40.0,
        "commanded_torque": 0.25,
        "node_id": 1,
    }
    values.update(changes)
    return DriveTruth(**values)


def frame_record(k: int, **changes: Any) -> CanFrame:
    values: dict[str, Any] = {
        "cycle": k,
        "id": 0x181,
        "dlc": 4,
        "data": k.to_bytes(4, "little"),
        "direction": Direction.RX,
    }
    values.update(changes)
    return CanFrame(**values)


def assert_table_holds(table: Table, records: list[tuple[int, Record]]) -> None:
    """Every field of every record equals the table's row (NaN == NaN, None cycle == -1)."""
    assert len(table) == len(records)
    spec = TOPICS[table.topic]
    for index, (log_time, record) in enumerate(records):
        row = table.row(index)
        assert row[LOG_TIME] == log_time
        for field in spec.fields:
            expected = getattr(record, field.name)
            got = row[field.name]
            if isinstance(expected, float) and not math.isfinite(expected):
                assert math.isnan(got), (index, field.name)
            elif expected is None:
                assert got == NO_CYCLE, (index, field.name)
            else:
                assert got == expected, (index, field.name, got, expected)


def write_trial(path: Path, n: int = 300, **options: Any) -> dict[str, list[tuple[int, Record]]]:
    """Record n cycles of all three topics; return what was given, by topic."""
    given: dict[str, list[tuple[int, Record]]] = {t: [] for t in TOPICS}

    def put(rec: Recorder, topic: str, log_time: int, record: Record) -> None:
        assert rec.record(topic, log_time, record)
        given[topic].append((log_time, record))

    with Recorder(
        path,
        metadata=METADATA,
        attachments=[("trial.toml", TOML, "application/toml")],
        **options,
    ) as rec:
        for k in range(n):
            base = 1_700_000_000_000_000_000 + k * 1_000_000
            put(rec, FRAMES_TOPIC, base, frame_record(k, id=0x80, dlc=0, data=b"", cycle=None))
            put(rec, FRAMES_TOPIC, base + 1000, frame_record(k, direction=Direction.TX))
            put(rec, CYCLE_TOPIC, base + 2000, cycle_record(k))
            put(rec, TRUTH_TOPIC, base + 3000, truth_record(k))
    return given


def test_round_trip_gives_every_record_back(tmp_path: Path) -> None:
    path = tmp_path / "trial.mcap"
    given = write_trial(path, n=300, chunk_size=4096)
    recording = read_recording(path)
    assert not recording.truncated and recording.problem == ""
    assert_table_holds(recording.frames, given[FRAMES_TOPIC])
    assert_table_holds(recording.cycles, given[CYCLE_TOPIC])
    assert_table_holds(recording.truth, given[TRUTH_TOPIC])
    assert recording.cycles["slack"].dtype == np.float64
    assert np.isnan(recording.cycles["slack"]).all()
    assert recording.frames["data"][5] == (2).to_bytes(4, "little")
    assert {k: v for k, v in recording.metadata.items() if k != "recorder"} == METADATA
    stats = recording.metadata["recorder"]
    assert (stats["written"], stats["dropped"], stats["rejected"]) == ("1200", "0", "0")
    assert stats["written /can/frames"] == "600"
    [attachment] = recording.attachments
    assert (attachment.name, attachment.media_type, attachment.data) == (
        "trial.toml",
        "application/toml",
        TOML,
    )
    assert recording.library.startswith("friction-hil-bench/")


def test_a_recording_from_before_u_sent_is_read_with_it_null(tmp_path: Path) -> None:
    """Cycles recorded before the link took force (``torque`` [N m], no ``u_sent``), before
    the cycles had a ``pattern`` and before they named their drive (``node_id``) read back
    with ``u_sent`` NaN, ``pattern`` empty, ``node_id`` null (-1) and everything else as
    recorded."""
    import json

    from mcap.writer import Writer

    old = {name: float(i) for i, name in enumerate(f.name for f in TOPICS[CYCLE_TOPIC].fields)}
    del old["u_sent"], old["pattern"], old["node_id"]
    old.update(cycle=0, fresh=True, torque=0.25)
    path = tmp_path / "old.mcap"
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("hil.ControllerCycle", "jsonschema", b"{}")
        channel = writer.register_channel(CYCLE_TOPIC, "json", schema)
        for k in range(3):
            message = json.dumps({**old, "cycle": k}).encode()
            writer.add_message(channel, k, message, k)
        writer.add_metadata("recorder", {"written": "3"})
        writer.finish()
    cycles = read_recording(path).cycles
    assert list(cycles["cycle"]) == [0, 1, 2] and np.all(np.isnan(cycles["u_sent"]))
    assert list(cycles["pattern"]) == ["", "", ""]
    assert list(cycles["node_id"]) == [-1, -1, -1]
    assert np.all(cycles["u_total"] == old["u_total"])
    assert "torque" not in cycles


def test_special_values_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "odd.mcap"
    odd_cycle = cycle_record(
        1, error=math.nan, u_total=math.inf, velocity=-math.inf, slack=-2.5e-4, fresh=False
    )
    odd_frames = [
        frame_record(2, id=0x1FFFFFFF, extended=True, dlc=8, data=bytes(range(8))),
        frame_record(3, id=0x605, remote=True, dlc=8, data=b"", cycle=None),
        frame_record(0, id=0x000, dlc=2, data=b"\x81\x00", cycle=0),
    ]
    with Recorder(path, metadata={}) as rec:
        rec.record(CYCLE_TOPIC, 0, odd_cycle)
        for k, frame in enumerate(odd_frames):
            rec.record(FRAMES_TOPIC, 2**63 - 10 + k, frame)
    recording = read_recording(path)
    assert_table_holds(recording.cycles, [(0, odd_cycle)])
    assert_table_holds(recording.frames, [(2**63 - 10 + k, f) for k, f in enumerate(odd_frames)])
    assert len(recording.truth) == 0 and recording.truth["t"].dtype == np.float64


def test_a_recording_without_messages(tmp_path: Path) -> None:
    with Recorder(tmp_path / "none.mcap", metadata={"trial": {"name": "idle"}}):
        pass
    recording = read_recording(tmp_path / "none.mcap")
    assert not recording.truncated and recording.problem == ""
    assert len(recording.frames) == len(recording.cycles) == len(recording.truth) == 0
    assert recording.metadata["recorder"]["written"] == "0"
    assert recording.time_span_ns() is None


def test_metadata_added_on_the_way_is_written_when_the_recorder_closes(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path, metadata={"trial": {"name": "t"}}) as rec:
        rec.record(CYCLE_TOPIC, 1, cycle_record(0))
        rec.add_metadata("run", {"cycles": "1"})
        rec.add_metadata("run", {"cycles": "2"})  # the same name again replaces it
        with pytest.raises(ConfigError, match=r"metadata\['trial'\]"):
            rec.add_metadata("trial", {"name": "again"})  # written at the start already
        with pytest.raises(ConfigError, match="'recorder'"):
            rec.add_metadata("recorder", {})
    with pytest.raises(RecorderClosedError):
        rec.add_metadata("late", {})
    recording = read_recording(path)
    assert recording.metadata["run"] == {"cycles": "2"} and "late" not in recording.metadata
    assert recording.metadata["trial"] == {"name": "t"} and "recorder" in recording.metadata


def test_stats_count_what_was_written(tmp_path: Path) -> None:
    with Recorder(tmp_path / "s.mcap", metadata={}) as rec:
        for k in range(50):
            rec.record(CYCLE_TOPIC, k, cycle_record(k))
    assert rec.stats == writer_module.RecorderStats(written=50, dropped=0, rejected=0, queued=0)


def test_existing_file_is_not_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "old.mcap"
    path.write_bytes(b"precious")
    with pytest.raises(RecordingExistsError) as caught:
        Recorder(path, metadata={})
    assert isinstance(caught.value, FileExistsError) and isinstance(caught.value, BenchError)
    assert str(path) in str(caught.value) and "\n" not in str(caught.value)
    assert path.read_bytes() == b"precious"
    with Recorder(path, metadata={}, overwrite=True) as rec:
        rec.record(TRUTH_TOPIC, 5, truth_record(0))
    assert len(read_recording(path).truth) == 1


def test_an_exception_still_leaves_a_finished_file(tmp_path: Path) -> None:
    path = tmp_path / "crash.mcap"
    with pytest.raises(ZeroDivisionError), Recorder(path, metadata=METADATA) as rec:
        for k in range(1000):
            rec.record(CYCLE_TOPIC, k * 1000, cycle_record(k))
        _ = 1 / 0
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 1000
    recording = read_recording(path)
    assert not recording.truncated and recording.problem == ""
    assert list(recording.cycles["cycle"]) == list(range(1000))


def test_close_is_idempotent_and_ends_recording(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "c.mcap", metadata={})
    rec.record(CYCLE_TOPIC, 1, cycle_record(0))
    rec.close()
    rec.close()
    assert rec.closed
    with pytest.raises(RecorderClosedError):
        rec.record(CYCLE_TOPIC, 2, cycle_record(1))
    assert len(read_recording(tmp_path / "c.mcap").cycles) == 1


def test_record_refuses_wrong_topic_type_and_time(tmp_path: Path) -> None:
    with Recorder(tmp_path / "m.mcap", metadata={}) as rec:
        with pytest.raises(RecordMismatchError, match="unknown topic"):
            rec.record("/nope", 0, cycle_record(0))
        with pytest.raises(RecordMismatchError, match="takes DriveTruth"):
            rec.record(TRUTH_TOPIC, 0, cycle_record(0))
        with pytest.raises(RecordMismatchError, match="integer"):
            rec.record(CYCLE_TOPIC, 1.5, cycle_record(0))  # type: ignore[arg-type]
        with pytest.raises(RecordMismatchError, match="2\\*\\*63"):
            rec.record(CYCLE_TOPIC, -1, cycle_record(0))
        with pytest.raises(RecordMismatchError, match="2\\*\\*63"):
            rec.record(CYCLE_TOPIC, 2**63, cycle_record(0))
        assert rec.record(CYCLE_TOPIC, np.int64(7), cycle_record(0))  # type: ignore[arg-type]
    assert read_recording(tmp_path / "m.mcap").cycles[LOG_TIME].tolist() == [7]


def test_badly_typed_record_is_rejected_not_fatal(tmp_path: Path) -> None:
    with Recorder(tmp_path / "r.mcap", metadata={}) as rec:
        rec.record(CYCLE_TOPIC, 0, cycle_record(0, t="later"))
        rec.record(CYCLE_TOPIC, 1, cycle_record(1))
    assert (rec.stats.written, rec.stats.rejected) == (1, 1)
    recording = read_recording(tmp_path / "r.mcap")
    assert recording.metadata["recorder"]["rejected"] == "1"
    assert "/controller/cycle" in recording.metadata["recorder"]["first_rejection"]
    assert recording.cycles["cycle"].tolist() == [1]


@pytest.mark.parametrize(
    ("metadata", "attachments"),
    [
        ({"recorder": {"a": "b"}}, []),
        ({"trial": {"seed": 3}}, []),
        ({}, [("trial.toml", "text, not bytes", "application/toml")]),
    ],
)
def test_bad_metadata_or_attachments_are_refused_before_the_file(
    tmp_path: Path, metadata: Any, attachments: Any
) -> None:
    with pytest.raises(ConfigError):
        Recorder(tmp_path / "x.mcap", metadata=metadata, attachments=attachments)
    assert not (tmp_path / "x.mcap").exists()


def test_record_never_waits_for_a_stuck_writer(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The writer thread hangs in its first encode; record() still returns at once, and what
    does not fit the tiny queue is counted as dropped, in the stats and in the file."""
    release = threading.Event()
    entered = threading.Event()
    encode = writer_module.encode_record

    def stuck_encode(record: Record) -> bytes:
        entered.set()
        release.wait(timeout=30.0)
        return encode(record)

    monkeypatch.setattr(writer_module, "encode_record", stuck_encode)
    path = tmp_path / "stuck.mcap"
    rec = Recorder(path, metadata={}, queue_size=4)
    try:
        rec.record(CYCLE_TOPIC, 0, cycle_record(0))
        assert entered.wait(timeout=30.0)  # the writer thread holds record 0 and hangs
        accepted = [rec.record(CYCLE_TOPIC, k, cycle_record(k)) for k in range(1, 1001)]
    finally:
        release.set()
        rec.close()
    assert accepted[:4] == [True] * 4 and not any(accepted[4:])
    assert rec.stats.dropped == 996 and rec.stats.written == 5
    recording = read_recording(path)
    assert recording.metadata["recorder"]["dropped"] == "996"
    assert recording.cycles["cycle"].tolist() == [0, 1, 2, 3, 4]


def test_records_written_by_the_caller_and_the_thread_come_back_in_order(tmp_path: Path) -> None:
    """write_some (a control loop's idle time) and the writer thread share the file."""
    path = tmp_path / "shared.mcap"
    given: list[tuple[int, Record]] = []
    by_caller = 0
    with Recorder(path, metadata=METADATA, poll_s=0.001) as rec:
        assert rec.write_some() == 0  # nothing queued
        for k in range(2000):
            log_time = 1_700_000_000_000_000_000 + k * 1000
            record = cycle_record(k)
            assert rec.record(CYCLE_TOPIC, log_time, record)
            given.append((log_time, record))
            by_caller += rec.write_some(limit=2)
    assert 0 < by_caller <= 2000
    recording = read_recording(path)
    assert not recording.truncated
    assert_table_holds(recording.cycles, given)
    assert recording.metadata["recorder"]["written"] == "2000"


def _wait_until(condition: Any, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.005)
    return True


def test_the_writer_thread_leaves_its_backlog_to_write_some(tmp_path: Path) -> None:
    """With thread_backlog = 100 the thread writes only what lies beyond the 100 newest
    records while write_some is being called; once the calls stop it writes the rest."""
    path = tmp_path / "backlog.mcap"
    given: list[tuple[int, Record]] = []
    # poll_s 0.2: the thread keeps the backlog while the calls are less than 0.4 s apart, far
    # more than a stall of this test's thread on a loaded machine
    with Recorder(path, metadata=METADATA, poll_s=0.2, thread_backlog=100) as rec:
        for k in range(250):
            rec.record(CYCLE_TOPIC, 1000 + k, cycle_record(k))
            given.append((1000 + k, cycle_record(k)))

        def calling_until(condition: Any, seconds: float) -> bool:
            """Keep a loop's write_some calls going (writing nothing) while waiting."""
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                rec.write_some(limit=0)
                if condition():
                    return True
                time.sleep(0.002)
            return condition()

        assert calling_until(lambda: rec.stats.written == 150, 10.0)
        calling_until(lambda: False, 0.5)  # more turns of the thread: the last 100 stay
        assert rec.stats.written == 150 and rec.stats.queued == 100
        assert rec.write_some(limit=30) == 30
        assert rec.stats.queued == 70
        assert _wait_until(lambda: rec.stats.queued == 0)  # no more calls: the thread takes them
    recording = read_recording(path)
    assert_table_holds(recording.cycles, given)
    assert recording.metadata["recorder"]["written"] == "250"


@pytest.mark.parametrize("backlog", [-1, 1.5, True, "10", 65536])
def test_a_bad_thread_backlog_is_refused_before_the_file(tmp_path: Path, backlog: Any) -> None:
    with pytest.raises(ConfigError, match="thread_backlog"):
        Recorder(tmp_path / "x.mcap", metadata={}, thread_backlog=backlog)
    assert not (tmp_path / "x.mcap").exists()
