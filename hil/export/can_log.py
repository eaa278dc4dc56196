"""A recording's CAN frames as python-can log files, and python-can logs as frames.

Writing goes through python-can's own writers (:class:`can.ASCWriter`, :class:`can.BLFWriter`,
:class:`can.CSVWriter`, :class:`can.MF4Writer`), so CANalyzer/CANoe (ASC, BLF), PCAN-View,
SavvyCAN and :class:`can.LogReader` open the traffic. Each recorded frame becomes one
:class:`can.Message` in the recorded order: ``timestamp`` its log time in s (absolute, the Unix
epoch), ``is_rx`` True for a frame the recording's tap received and False for one it sent,
``channel`` 0 (CAN 1 in ASC and BLF numbering).

The bench records the bus from one tap, the controller's port, which never hears its own frames
(:mod:`hil.bus.loopback` refuses ``receive_own_messages``): every frame on the bus is in the
recording once, as tx (the controller sent it: SYNC, RPDOs, SDO requests, NMT) or as rx (the
drive sent it: TPDOs, SDO responses, EMCY, heartbeats). Nothing is exported twice; a tool sees the
bus as the controller's interface saw it.

Reading (:func:`read_can_log`) takes whatever :class:`can.LogReader` reads (asc, blf, csv, mf4,
trc, ...) and gives the frames as :class:`~hil.recording.schemas.CanFrame` records with their
log times; error frames and CAN FD frames are counted and left out (the recording's frames are
CAN 2.0). A log without direction (CSV) reads as rx.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import can

from hil.export.errors import CanLogError, MissingExtraError
from hil.recording.reader import LOG_TIME, Table
from hil.recording.schemas import CanFrame, Direction, frame_from_message

__all__ = ["CAN_FORMATS", "CanLog", "messages_of", "read_can_log", "write_can_log"]

CAN_FORMATS: Final[dict[str, type[can.io.generic.MessageWriter]]] = {
    "asc": can.ASCWriter,
    "blf": can.BLFWriter,
    "csv": can.CSVWriter,
    "mf4": can.MF4Writer,
}
"""Format name (= file suffix) -> python-can's writer."""
CHANNEL: Final = 0


def messages_of(frames: Table) -> Iterator[can.Message]:
    """The frames of a recording as python-can messages, in the recorded order."""
    columns = (
        frames[LOG_TIME], frames["id"], frames["extended"], frames["remote"], frames["dlc"],
        frames["data"], frames["direction"],
    )  # fmt: skip
    for log_time, can_id, extended, remote, dlc, data, direction in zip(*columns, strict=True):
        yield can.Message(
            timestamp=int(log_time) / 1e9,
            arbitration_id=int(can_id),
            is_extended_id=bool(extended),
            is_remote_frame=bool(remote),
            dlc=int(dlc),
            data=bytes(data),
            is_rx=str(direction) == Direction.RX,
            channel=CHANNEL,
        )


def write_can_log(frames: Table, path: Path, fmt: str) -> int:
    """Write ``frames`` to ``path`` with python-can's writer for ``fmt``; returns the count.

    :raises MissingExtraError: for ``mf4`` without asammdf (the ``mf4`` extra)."""
    if fmt == "mf4" and importlib.util.find_spec("asammdf") is None:
        raise MissingExtraError("--format mf4", "asammdf", "mf4")
    count = 0
    writer = CAN_FORMATS[fmt](path)
    try:
        for msg in messages_of(frames):
            writer.on_message_received(msg)
            count += 1
    finally:
        writer.stop()
    return count


@dataclass(frozen=True)
class CanLog:
    """The frames of a CAN log.

    :param path: the file.
    :param frames: (log time [ns], record) in file order.
    :param skipped: error frames and CAN FD frames left out.
    """

    path: Path
    frames: list[tuple[int, CanFrame]]
    skipped: int


def read_can_log(path: Path) -> CanLog:
    """Read a python-can log (any format :class:`can.LogReader` knows, by suffix).

    :raises CanLogError: for a missing file, an unknown suffix or a file that does not parse.
    """
    if not path.is_file():
        raise CanLogError(path, "no such file; expected an MCAP recording or a python-can log")
    frames: list[tuple[int, CanFrame]] = []
    skipped = 0
    try:
        with can.LogReader(path) as reader:
            for msg in reader:
                if msg.is_error_frame or msg.is_fd:
                    skipped += 1
                    continue
                direction = Direction.RX if msg.is_rx else Direction.TX
                frames.append(frame_from_message(msg, direction))
    except ValueError as err:
        if "No read support" in str(err):
            raise CanLogError(
                path, "is no log python-can reads (.asc, .blf, .csv, .mf4, .trc, ...) nor .mcap"
            ) from err
        raise CanLogError(path, f"does not parse as a {path.suffix} CAN log ({err})") from err
    except Exception as err:  # the readers raise what their parsers raise
        raise CanLogError(path, f"does not parse as a {path.suffix} CAN log ({err})") from err
    return CanLog(path, frames, skipped)
