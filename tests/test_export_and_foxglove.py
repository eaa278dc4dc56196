"""Recordings out to other tools (issue 14): python-can logs read back by ``can.LogReader``,
CSV/Parquet tables equal to the recording's fields, a CAN log analysed from its frames alone,
the ``/log`` and ``/can/pdo`` topics, the shipped Foxglove layout and the live view.

One bus trial serves most tests: the HapticMaster reversal without compensation on the
standard PDO plan, with software position limits [-0.01, 0.05] m that the reversal (down to
-0.2 m) crosses after about 0.4 s: the drive faults with EMCY 0x8612 and the trial aborts.
"""

from __future__ import annotations

import base64
import importlib.util
import json
import math
import os
import re
import socket
import struct
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import can
import numpy as np
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from numpy.typing import NDArray

import hil.export.export as export_module
from hil.cli.main import cli
from hil.export.columns import column_name
from hil.export.errors import ExportExistsError
from hil.export.export import export_recording
from hil.recording import CYCLE_TOPIC, TOPICS, TRUTH_TOPIC, Recording
from hil.recording.live import FOXGLOVE_LAYOUT, LiveServer
from hil.recording.log_topic import LOG_TOPIC, LogLevel
from hil.recording.reader import LOG_TIME, NO_CYCLE, Table, read_recording
from hil.recording.schemas import PDO_TOPIC, Kind
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.runner import execute_trial
from hil.trial.spec import TrialSpec, load_trial

LIMITS = (-0.01, 0.05)  # [m] the reversal crosses -0.01 m after about 0.4 s
RATE = 2000.0  # [Hz] the standard plan's 400 bit a cycle: 80 % of 1 Mbit/s


def _spec(duration: float) -> TrialSpec:
    spec = load_trial("hapticmaster-pd-none").with_overrides(
        position_limits=LIMITS, duration=duration, rate=RATE
    )
    return replace(spec, pdo="standard")


@pytest.fixture(scope="module")
def faulted(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    """The bus trial, read back from its file."""
    path = tmp_path_factory.mktemp("export") / "limits.mcap"
    result = execute_trial(prepare_trial(_spec(1.0), output=path))
    assert "EMCY 0x8612" in result.aborted
    return read_recording(path)


# -- python-can logs ----------------------------------------------------------------------


def _read_back(path: Path, **kwargs: object) -> list[can.Message]:
    with can.LogReader(path, **kwargs) as reader:
        return list(reader)


def _assert_frames_equal(table: Table, back: list[can.Message], times: NDArray[Any]) -> None:
    """Ids, data, lengths and order equal; times within 1 us."""
    assert len(back) == len(table)
    assert [m.arbitration_id for m in back] == list(table["id"])
    assert [bytes(m.data) for m in back] == list(table["data"])
    assert [m.dlc for m in back] == list(table["dlc"])
    stamps = np.array([m.timestamp for m in back])
    assert np.max(np.abs(stamps - times)) < 1e-6  # s


@pytest.mark.parametrize("fmt", ["asc", "blf"])
def test_frames_written_as_a_python_can_log_read_back_equal(
    faulted: Recording, tmp_path: Path, fmt: str
) -> None:
    out = export_recording(faulted.path, fmt, tmp_path / f"bus.{fmt}").files[0]
    frames = faulted.frames
    seconds = frames[LOG_TIME] * 1e-9
    if fmt == "asc":  # ASC keeps times relative to its first frame (the header: to the ms)
        back = _read_back(out, relative_timestamp=True)
        _assert_frames_equal(frames, back, seconds - seconds[0])
    else:  # BLF keeps them absolute
        back = _read_back(out)
        _assert_frames_equal(frames, back, seconds)
    assert [m.is_rx for m in back] == list(frames["direction"] == "rx")
    assert {m.is_rx for m in back} == {True, False}  # both ways, each frame once


@pytest.mark.skipif(importlib.util.find_spec("asammdf") is None, reason="extra mf4 not installed")
def test_frames_written_as_mf4_read_back_equal(faulted: Recording, tmp_path: Path) -> None:
    out = export_recording(faulted.path, "mf4", tmp_path / "bus.mf4").files[0]
    back = _read_back(out)
    _assert_frames_equal(faulted.frames, back, faulted.frames[LOG_TIME] * 1e-9)


# -- tables -------------------------------------------------------------------------------


def _expected(recording: Recording, topic: str) -> dict[str, list[object]]:
    """The recording's columns as the tables must hold them (null for NO_CYCLE)."""
    table = recording.table(topic)
    columns: dict[str, list[object]] = {LOG_TIME: table[LOG_TIME].tolist()}
    for spec in TOPICS[topic].fields:
        values = table[spec.name].tolist()
        if spec.kind is Kind.OPTIONAL_INT:
            values = [None if v == NO_CYCLE else v for v in values]
        columns[column_name(spec)] = values
    return columns


def _same(a: list[object], b: list[object]) -> bool:
    def norm(v: object) -> object:  # NaN, and null (CSV reads "nan" as null), alike
        return "null" if v is None or (isinstance(v, float) and math.isnan(v)) else v

    return [norm(v) for v in a] == [norm(v) for v in b]


def test_parquet_and_csv_tables_equal_the_recordings_fields(
    faulted: Recording, tmp_path: Path
) -> None:
    export_recording(faulted.path, "parquet", tmp_path / "pq")
    export_recording(faulted.path, "csv", tmp_path / "csv")
    for topic, stem in ((CYCLE_TOPIC, "cycle"), (TRUTH_TOPIC, "truth"), (PDO_TOPIC, "pdo")):
        expected = _expected(faulted, topic)
        for table in (
            pq.read_table(tmp_path / "pq" / f"{stem}.parquet"),
            pa_csv.read_csv(tmp_path / "csv" / f"{stem}.csv"),
        ):
            assert table.column_names == list(expected)
            for name, values in expected.items():
                got = table.column(name).to_pylist()
                if name == "pattern":
                    got = ["" if v is None else v for v in got]  # CSV: empty string is null
                assert _same(got, values), (stem, name)
    cycle = pq.read_table(tmp_path / "pq" / "cycle.parquet").column_names
    assert {
        "t_s",
        "position_m",
        "velocity_m_per_s",
        "u_total_N",
        "ref_acceleration_m_per_s2",
    } <= set(cycle)
    for log in (
        pq.read_table(tmp_path / "pq" / "log.parquet"),
        pa_csv.read_csv(tmp_path / "csv" / "log.csv"),
    ):  # the /log events, the fault among them
        assert log.column("log_time_ns").to_pylist() == [e.time_ns for e in faulted.log]
        assert log.column("message").to_pylist() == [e.message for e in faulted.log]
        assert log.column("level").to_pylist() == [e.level.name for e in faulted.log]
    frames = pq.read_table(tmp_path / "pq" / "frames.parquet")
    assert frames.column("data").to_pylist() == list(faulted.frames["data"])
    assert frames.column("direction").to_pylist() == list(faulted.frames["direction"])
    # frames.csv is python-can's own CSV
    back = _read_back(tmp_path / "csv" / "frames.csv")
    assert [bytes(m.data) for m in back] == list(faulted.frames["data"])
    assert (
        base64.b64encode(faulted.frames["data"][1]).decode()
        in (tmp_path / "csv" / "frames.csv").read_text()
    )


def test_export_errors_name_the_option_the_file_and_keep_what_exists(
    faulted: Recording, tmp_path: Path
) -> None:
    runner = CliRunner()
    unknown = runner.invoke(cli, ["export", str(faulted.path), "--format", "xls"])
    assert unknown.exit_code == 2 and "--format" in unknown.output and "parquet" in unknown.output
    out = tmp_path / "kept.asc"
    out.write_text("someone's log\n")
    kept = runner.invoke(cli, ["export", str(faulted.path), "--format", "asc", "--out", str(out)])
    assert kept.exit_code == 1 and str(out) in kept.output and "--force" in kept.output
    assert out.read_text() == "someone's log\n"
    forced = ["export", str(faulted.path), "--format", "asc", "--out", str(out), "--force"]
    assert runner.invoke(cli, forced).exit_code == 0
    assert len(_read_back(out)) == len(faulted.frames)
    missing = runner.invoke(cli, ["export", str(tmp_path / "nosuch.mcap"), "--format", "blf"])
    assert missing.exit_code == 1 and "nosuch.mcap" in missing.output
    assert "Traceback" not in missing.output


def test_an_existing_output_is_refused_before_the_recording_is_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def never(path: Path) -> Recording:
        raise AssertionError(f"{path} read although the output is refused")

    monkeypatch.setattr(export_module, "read_recording", never)
    recording = tmp_path / "long.mcap"
    recording.write_bytes(b"")
    log, tables = tmp_path / "kept.blf", tmp_path / "tables"
    tables.mkdir()
    for kept in (log, tables / "cycle.parquet"):
        kept.write_text("someone's file\n")
    for fmt, out in (("blf", log), ("parquet", tables)):
        with pytest.raises(ExportExistsError):
            export_recording(recording, fmt, out)
    assert log.read_text() == (tables / "cycle.parquet").read_text() == "someone's file\n"
    assert sorted(p.name for p in tables.iterdir()) == ["cycle.parquet"]


# -- a CAN log analysed from its frames ---------------------------------------------------


def test_analyze_reads_a_can_log_and_says_what_frames_cannot_tell(
    faulted: Recording, tmp_path: Path
) -> None:
    log = export_recording(faulted.path, "blf", tmp_path / "session.blf").files[0]
    result = CliRunner().invoke(cli, ["analyze", str(log), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["frames"] == len(faulted.frames)
    assert report["pdo_mapping"] == "from the log's SDO transfers"
    assert report["scaling"] == "from the log's SDO transfers"
    sync = faulted.frames[LOG_TIME][faulted.frames["id"] == 0x080]
    assert report["sync_frames"] == len(sync)
    assert report["sync_period_source"] == "SDO 0x1006 in the log"
    assert report["sync_jitter"]["period_s"] == pytest.approx(1 / RATE)
    assert report["sync_period_median_s"] == pytest.approx(
        np.median(np.diff(sync)) * 1e-9, abs=1e-6
    )
    # the drive's reported positions, as the recording decoded them; the cycles saw them up to
    # the fault, the log also the TPDOs after it (the drive braking to the limit)
    reported = faulted.pdo["position"]
    assert report["feedback"]["position_min"] == np.nanmin(reported)
    assert report["feedback"]["position_max"] == np.nanmax(reported)
    assert report["feedback"]["position_min"] <= faulted.cycles["position"].min()
    # it faulted on its braking distance, just before the limit, and stopped there
    assert LIMITS[0] < report["feedback"]["position_min"] < LIMITS[0] + 1e-3
    assert report["bus"]["bits_worst"] > 0 and report["bus"]["load_worst"] > 0
    assert any("EMCY 0x8612" in e for e in report["events"])
    assert any("tracking" in w or "errors" in w for w in report["not_from_frames"])
    text = CliRunner().invoke(cli, ["analyze", str(log)]).output
    assert "not computable from frames alone" in text and "SYNC" in text


# -- the log and PDO topics ---------------------------------------------------------------


def test_the_log_topic_tells_start_state_changes_emcy_and_the_abort(faulted: Recording) -> None:
    messages = [(e.level, e.message) for e in faulted.log]
    assert messages[0][1].startswith("trial hapticmaster-pd-none started: engine bus")
    assert any("-> OPERATION_ENABLED" in m for _, m in messages)
    emcy = [m for lvl, m in messages if "EMCY 0x8612 REFERENCE_LIMIT" in m]
    assert emcy and "POSITION_BELOW_MIN" in emcy[0]
    assert (LogLevel.ERROR, next(m for m in messages if "-> FAULT" in m[1])[1]) in messages
    end = messages[-1]
    assert end[0] is LogLevel.ERROR and end[1].startswith("trial ended: DRIVE FAULT after")
    assert "EMCY 0x8612 position limit" in end[1]
    # the start before the first frame (the drive's process starts after it), the end after
    # the last cycle
    assert faulted.log[0].time_ns <= faulted.frames[LOG_TIME][0]
    assert faulted.log[-1].time_ns >= faulted.cycles[LOG_TIME][-1]


def test_the_pdo_topic_equals_the_cycles_feedback(faulted: Recording) -> None:
    pdo, cycles = faulted.pdo, faulted.cycles
    # one record per cycle; the cycle the drive faulted in has its PDOs but no cycle record
    in_cycles = np.isin(pdo["cycle"], cycles["cycle"])
    assert np.array_equal(pdo["cycle"][in_cycles], cycles["cycle"])
    assert len(np.unique(pdo["cycle"][pdo["cycle"] != NO_CYCLE])) == len(cycles) + 1
    for name in ("position", "velocity"):
        assert np.array_equal(pdo[name][in_cycles], cycles[name])
    # the force sent, as the drive got it (per mille of the rated torque)
    step = np.min(np.abs(np.diff(np.unique(pdo["target_force"][in_cycles]))))
    assert np.max(np.abs(pdo["target_force"][in_cycles] - cycles["u_sent"])) <= step / 2 + 1e-9
    assert np.all(np.isfinite(pdo["force"][in_cycles]))  # the standard plan carries torque
    assert set(pdo["controlword"][in_cycles]) == {0x000F}
    assert faulted.metadata["recorder"]["written /can/pdo"] == str(len(pdo))


def test_the_direct_engine_logs_its_story_and_has_no_pdo_topic(tmp_path: Path) -> None:
    run = run_direct(prepare_trial(_spec(0.6), output=tmp_path / "d.mcap"), record=True)
    back = read_recording(tmp_path / "d.mcap")
    assert [e.message for e in back.log] == [e.message for e in run.recording.log]
    messages = [e.message for e in back.log]
    assert "engine direct" in messages[0] and messages[-1].startswith("trial ended: DRIVE FAULT")
    assert any("EMCY 0x8612 REFERENCE_LIMIT" in m for m in messages)
    assert any("-> FAULT" in m for m in messages)
    assert len(back.pdo) == 0 and len(back.frames) == 0


# -- Foxglove -----------------------------------------------------------------------------

_PATH = re.compile(r"^(?P<topic>/[\w/]+)(\{(?P<filter>\w+)==\d+\})?\.(?P<field>\w+)$")


def _paths(config: object) -> list[str]:
    found: list[str] = []
    if isinstance(config, dict):
        for key, value in config.items():
            if key in ("value", "topicPath", "topicToRender") and isinstance(value, str):
                found.append(value)
            else:
                found += _paths(value)
    elif isinstance(config, list):
        for item in config:
            found += _paths(item)
    return found


def test_the_shipped_layout_names_only_topics_and_fields_of_the_recording() -> None:
    layout = json.loads(FOXGLOVE_LAYOUT.read_text(encoding="utf-8"))
    panels = layout["configById"]
    plots = {k: v for k, v in panels.items() if k.startswith("Plot!")}
    assert {"RosOut!log", "RawMessages!frames"} <= set(panels)
    fields = {topic: {f.name for f in spec.fields} for topic, spec in TOPICS.items()}
    topics = {*fields, LOG_TOPIC}
    for config in panels.values():
        for path in _paths(config):
            if path in topics:
                continue
            match = _PATH.match(path)
            assert match, path
            assert match["field"] in fields[match["topic"]], path
            assert match["filter"] is None or match["filter"] in fields[match["topic"]], path
    against_t = [p for p in plots.values() if p["xAxisVal"] == "custom"]
    assert {p["xAxisPath"]["value"].rsplit(".", 1)[1] for p in against_t} == {"t"}
    named = {path.rsplit(".", 1)[1] for p in against_t for path in _paths(p["paths"])}
    assert {"error", "velocity", "u_friction", "u_total", "friction_force"} <= named
    referenced = json.dumps(layout["layout"])
    assert all(panel in referenced for panel in panels)


_SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
"""The Foxglove WebSocket protocol's names: the SDK 0.30 server takes only the second (the same
protocol under the SDK's name), Foxglove offers both."""


def _ws_connect(port: int) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            f"Sec-WebSocket-Protocol: {', '.join(_SUBPROTOCOLS)}\r\n\r\n"
        ).encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        head += sock.recv(1)
    assert b" 101 " in head.split(b"\r\n")[0]
    agreed = re.search(rb"sec-websocket-protocol: ([\w.]+)", head, re.IGNORECASE)
    assert agreed is not None and agreed[1].decode() in _SUBPROTOCOLS
    return sock


def _recv_exactly(sock: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed")
        data += chunk
    return data


def _ws_frame(sock: socket.socket) -> tuple[int, bytes]:
    first, second = _recv_exactly(sock, 2)
    length = second & 0x7F
    if length == 126:
        length = struct.unpack(">H", _recv_exactly(sock, 2))[0]
    elif length == 127:
        length = struct.unpack(">Q", _recv_exactly(sock, 8))[0]
    return first & 0x0F, _recv_exactly(sock, length)


def _ws_close(sock: socket.socket) -> None:
    """The closing handshake (a reset would have the server log an error from its thread)."""
    sock.sendall(bytes([0x88, 0x80]) + os.urandom(4))
    sock.settimeout(5.0)
    try:
        while _ws_frame(sock)[0] != 8:
            pass
    except (TimeoutError, ConnectionError):
        pass
    sock.close()


def _ws_send_text(sock: socket.socket, text: str) -> None:
    payload, mask = text.encode(), os.urandom(4)
    header = bytes([0x81]) + (
        bytes([0x80 | len(payload)])
        if len(payload) < 126
        else bytes([0x80 | 126]) + struct.pack(">H", len(payload))
    )
    sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))


@pytest.mark.skipif(importlib.util.find_spec("foxglove") is None, reason="extra live not installed")
def test_live_view_serves_every_topic_over_the_foxglove_websocket(tmp_path: Path) -> None:
    with LiveServer(0) as server:
        sock = _ws_connect(server.port)
        channels: dict[str, int] = {}
        while len(channels) < len(server.topics):
            opcode, payload = _ws_frame(sock)
            if opcode == 1:
                message = json.loads(payload)
                if message["op"] == "advertise":
                    channels.update({c["topic"]: c["id"] for c in message["channels"]})
        assert set(channels) == {*TOPICS, LOG_TOPIC}
        by_subscription = dict(enumerate(channels))
        subscribe = [{"id": i, "channelId": channels[t]} for i, t in by_subscription.items()]
        _ws_send_text(sock, json.dumps({"op": "subscribe", "subscriptions": subscribe}))
        time.sleep(0.3)  # the server takes the subscription in
        counts = dict.fromkeys(channels, 0)

        def receive() -> None:
            sock.settimeout(5.0)
            try:
                while not all(counts.values()):
                    opcode, payload = _ws_frame(sock)
                    if opcode == 2 and payload[0] == 1:  # message data
                        (subscription,) = struct.unpack_from("<I", payload, 1)
                        counts[by_subscription[subscription]] += 1
                        json.loads(payload[13:])  # the JSON the recording holds
            except (TimeoutError, ConnectionError):
                pass

        reader = threading.Thread(target=receive)
        reader.start()
        spec = _spec(0.3)
        result = execute_trial(prepare_trial(spec, output=tmp_path / "live.mcap"), live=server)
        reader.join(10.0)
        _ws_close(sock)
    assert result.cycles > 0
    assert all(counts.values()), counts
    assert len(read_recording(tmp_path / "live.mcap").cycles) == result.cycles  # still recorded


def test_live_with_the_direct_engine_names_the_option(tmp_path: Path) -> None:
    out = tmp_path / "x.mcap"
    result = CliRunner().invoke(
        cli, ["run", "--engine", "direct", "--live", "--duration", "0.1", "--out", str(out)]
    )
    assert result.exit_code == 2 and "--live" in result.output
    assert not out.exists()


def test_a_table_export_that_fails_leaves_every_table_as_it_was(
    faulted: Recording, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With --force over an earlier export, a failure while writing the fourth table leaves
    all of the earlier tables (not three new ones beside old ones), and no partial file."""
    from hil.export import tables

    folder = tmp_path / "tables"
    export_recording(faulted.path, "csv", folder)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    real, calls = tables.write_table, []

    def failing(recording: Recording, topic: str, path: Path, fmt: tables.TableFormat) -> None:
        calls.append(topic)
        if len(calls) == 4:
            raise OSError(28, "No space left on device")
        real(recording, topic, path, fmt)

    monkeypatch.setattr("hil.export.export.write_table", failing)
    with pytest.raises(Exception, match="No space left"):
        export_recording(faulted.path, "csv", folder, force=True)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_exporting_a_recording_cut_short_says_so_and_exports_what_it_holds(
    faulted: Recording, tmp_path: Path
) -> None:
    cut = tmp_path / "cut.mcap"
    data = faulted.path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    result = CliRunner().invoke(cli, ["export", str(cut), "--format", "blf"])
    assert result.exit_code == 0, result.output
    assert "warning: " in result.stderr and "cut short" in result.stderr
    back = _read_back(tmp_path / "cut.blf")
    assert 0 < len(back) < len(faulted.frames)
