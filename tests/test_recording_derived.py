"""The topics the recorder derives from the frames (``/can/pdo``, ``/log``), from frames built
byte by byte as CiA 301/402 lays them out, a live sink that fails without costing the
recording, and warnings on ``/log`` at the time they are issued."""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import pytest

from hil.export.frames_analysis import mappings_from_sdo
from hil.link.pdo_plan import STANDARD
from hil.recording import FRAMES_TOPIC, CanFrame, Direction, Recorder, read_recording
from hil.recording.log_topic import LOG_TOPIC, LogEntry, LogLevel
from hil.recording.pdo_decoder import FrameDecoder
from hil.recording.schemas import PDO_TOPIC, PdoSignals
from hil.trial.story import logged_warnings

NODE = 5  # COB-IDs: TPDO1 0x185, TPDO2 0x285, RPDO1 0x205, EMCY 0x085, SDO 0x585 / 0x605
LEAD = 0.01  # [m/rev] 0x6092: 10000 um per revolution
COUNTS = 4096  # [counts/rev] 0x608F:1
RATED = 0.5  # [N m] 0x6076: 500 mN m


def _frame(cob_id: int, hex_data: str, cycle: int | None = None) -> CanFrame:
    data = bytes.fromhex(hex_data)
    tx = cob_id in (0x080, 0x205, 0x605)
    return CanFrame(
        cycle=cycle, id=cob_id, dlc=len(data), data=data,
        direction=Direction.TX if tx else Direction.RX,
    )  # fmt: skip


# the scaling as the link reads it (SDO upload responses, expedited, CiA 301 byte layout)
_SCALING = (
    _frame(0x585, "438F600100100000"),  # 0x608F:1 = 4096
    _frame(0x585, "43766000F4010000"),  # 0x6076 = 500 mN m
    _frame(0x585, "4392600110270000"),  # 0x6092:1 = 10000 um
    _frame(0x585, "4392600201000000"),  # 0x6092:2 = 1 rev
)


def _period(cycle: int, statusword: int) -> list[CanFrame]:
    """SYNC, then TPDO1 (statusword, position 2048 counts), TPDO2 (velocity 4096 counts/s,
    torque -50 per mille, error code 0) and RPDO1 (controlword 0x000F, target 100 per mille)."""
    word = statusword.to_bytes(2, "little").hex()
    return [
        _frame(0x080, "", cycle),
        _frame(0x185, f"{word}00080000", cycle),
        _frame(0x285, "00100000CEFF0000", cycle),
        _frame(0x205, "0F006400", cycle),
    ]


def _decode(frames: list[CanFrame]) -> tuple[list[PdoSignals], list[LogEntry]]:
    decoder = FrameDecoder(NODE, STANDARD.mappings(NODE))
    derived = []
    for k, frame in enumerate(frames):
        derived += decoder.frame(1_000 * k, frame) or []
    derived += decoder.finish()
    pdo = [r for topic, _, r in derived if topic == PDO_TOPIC]
    log = [r for topic, _, r in derived if topic == LOG_TOPIC]
    assert all(isinstance(r, PdoSignals) for r in pdo) and all(isinstance(e, LogEntry) for e in log)
    return pdo, log  # type: ignore[return-value]


def test_pdo_signals_in_si_from_the_scaling_the_sdo_transfers_gave() -> None:
    pdo, _ = _decode([*_SCALING, *_period(0, 0x1237), *_period(1, 0x1237)])
    assert len(pdo) == 2 and [p.cycle for p in pdo] == [0, 1]
    p = pdo[0]
    assert (p.node_id, p.statusword, p.controlword, p.error_code) == (NODE, 0x1237, 0x000F, 0)
    assert (p.position_raw, p.velocity_raw, p.torque_raw, p.target_torque_raw) == (
        2048,
        4096,
        -50,
        100,
    )
    assert p.position == pytest.approx(2048 / COUNTS * LEAD, rel=1e-12)  # half a revolution
    assert p.velocity == pytest.approx(4096 / COUNTS * LEAD, rel=1e-12)  # one rev/s
    # torque per mille of the rated torque, as the force at the nut of a lossless screw
    assert p.force == pytest.approx(-0.050 * RATED * 2 * math.pi / LEAD, rel=1e-12)
    assert p.target_force == pytest.approx(0.100 * RATED * 2 * math.pi / LEAD, rel=1e-12)


def test_without_the_scaling_the_signals_stay_in_drive_units() -> None:
    pdo, _ = _decode(_period(0, 0x1237))
    assert pdo[0].position_raw == 2048 and math.isnan(pdo[0].position)


def test_state_changes_logged_once_each_from_sdo_reads_and_tpdos() -> None:
    frames = [
        _frame(0x585, "4B41600050020000"),  # SDO upload 0x6041 = 0x0250 SWITCH_ON_DISABLED
        *_period(0, 0x1237),  # OPERATION_ENABLED
        *_period(1, 0x1237),  # the same state: nothing new
        *_period(2, 0x1637),  # still OPERATION_ENABLED (other bits changed)
        *_period(3, 0x0218),  # FAULT
    ]
    _, log = _decode(frames)
    assert [(e.level, e.message) for e in log] == [
        (LogLevel.INFO, "CiA 402 state unknown -> SWITCH_ON_DISABLED (statusword 0x0250)"),
        (
            LogLevel.INFO,
            "CiA 402 state SWITCH_ON_DISABLED -> OPERATION_ENABLED (statusword 0x1237)",
        ),
        (LogLevel.ERROR, "CiA 402 state OPERATION_ENABLED -> FAULT (statusword 0x0218)"),
    ]
    assert {e.name for e in log} == {f"node {NODE}"}
    assert [e.time_ns for e in log] == [0, 2_000, 14_000]  # the frames' log times


def test_emcy_error_code_le16_register_and_manufacturer_bytes() -> None:
    frames = [
        _frame(0x085, "1286210418FCFFFF"),  # 0x8612, register 0x21, condition 4, -1000 counts
        _frame(0x085, "0000000000000000"),  # error reset
        _frame(0x086, "1286210418FCFFFF"),  # another node's EMCY
        _frame(0x085, "1286"),  # no EMCY (CiA 301: 8 bytes): a warning, with its bytes
    ]
    _, log = _decode(frames)
    assert len(log) == 3
    fault, reset, malformed = log
    assert malformed.level is LogLevel.WARNING and malformed.name == f"node {NODE}"
    assert malformed.message.startswith("malformed EMCY frame (2 bytes: 1286)")
    assert fault.level is LogLevel.ERROR and fault.message == (
        "EMCY 0x8612 REFERENCE_LIMIT, error register 0x21 (GENERIC, DEVICE_PROFILE), "
        "condition POSITION_BELOW_MIN, manufacturer bytes 0418fcffff"
    )
    assert reset.level is LogLevel.INFO and reset.message.startswith("EMCY 0x0000 NO_ERROR")


def test_a_failing_live_sink_costs_the_recording_nothing(tmp_path: Path) -> None:
    calls: list[str] = []

    def sink(topic: str, log_time: int, data: bytes) -> None:
        calls.append(topic)
        if len(calls) == 3:
            raise ConnectionError("the viewer went away")

    path = tmp_path / "live.mcap"
    with Recorder(path, metadata={}, live=sink) as recorder:
        recorder.decode_frames(FrameDecoder(NODE, STANDARD.mappings(NODE)))
        for k, frame in enumerate(f for c in range(50) for f in _period(c, 0x1237)):
            assert recorder.record(FRAMES_TOPIC, 1_000_000 + k, frame)
    back = read_recording(path)
    assert not back.truncated and back.problem == ""
    assert len(back.frames) == 200 and len(back.pdo) == 50
    assert len(calls) == 3  # not called after it failed
    assert back.metadata["recorder"]["live_stopped"].endswith("the viewer went away")


def test_a_warning_is_logged_when_it_is_issued_and_shown_at_once() -> None:
    logged: list[LogEntry] = []
    shown: list[str] = []

    def show(message: Warning | str, *args: object) -> None:
        shown.append(str(message))

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        with logged_warnings(logged.append):
            before = time.time_ns()
            warnings.warn("the bus is busy", RuntimeWarning, stacklevel=1)
            assert shown == ["the bus is busy"] and len(logged) == 1  # not at the end
            after = time.time_ns()
        assert warnings.showwarning is show  # restored
    (entry,) = logged
    assert before <= entry.time_ns <= after
    assert (entry.level, entry.message, entry.name) == (
        LogLevel.WARNING,
        "RuntimeWarning: the bus is busy",
        "warnings",
    )
    assert entry.file == __file__ and entry.line > 0


def test_dummy_entries_are_skipped_with_no_signal() -> None:
    """A mapping padded with CiA 301 dummies, as a CAN log's SDO downloads configured it: RPDO1
    controlword, 16-bit dummy 0x00060010, target torque; TPDO1 statusword, 8-bit dummy
    0x00050008, position. The dummy bytes (0xFFFF, 0xAB: whatever a sender put there) give
    no signal and shift nothing."""
    configured = {
        (0x1400, 1): 0x205, (0x1600, 0): 3,
        (0x1600, 1): 0x60400010, (0x1600, 2): 0x00060010, (0x1600, 3): 0x60710010,
        (0x1800, 1): 0x185, (0x1A00, 0): 3,
        (0x1A00, 1): 0x60410010, (0x1A00, 2): 0x00050008, (0x1A00, 3): 0x60640020,
    }  # fmt: skip
    mappings = mappings_from_sdo(configured, NODE)
    assert [len(m) for m in mappings.values()] == [3, 3]
    decoder = FrameDecoder(NODE, mappings)
    frames = [
        _frame(0x080, "", 0),
        _frame(0x185, "3712AB00080000", 0),
        _frame(0x205, "0F00FFFF6400", 0),
    ]
    derived = [d for k, f in enumerate(frames) for d in decoder.frame(k, f) or []]
    (signals,) = [r for topic, _, r in derived + decoder.finish() if topic == PDO_TOPIC]
    assert isinstance(signals, PdoSignals)
    assert (signals.statusword, signals.controlword) == (0x1237, 0x000F)
    assert (signals.position_raw, signals.target_torque_raw) == (2048, 100)
