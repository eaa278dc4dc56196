"""Trial recordings: one MCAP file per trial with every CAN frame, controller cycle and drive
cycle, written without blocking the control loop and readable after a crash.

* :mod:`hil.recording.schemas`: the records (frozen dataclasses) and their JSON schemas.
* :mod:`hil.recording.writer`: :class:`Recorder`, the non-blocking MCAP writer, on
  :mod:`hil.recording.chunk_writer` (mcap's writer with a cheaper ``add_message``).
* :mod:`hil.recording.reader`: :func:`read_recording`, also for files cut short.
* :mod:`hil.recording.trial_taps`: what a trial's loop records and when, with the drive's
  truth stream (:mod:`hil.recording.truth_receiver`) and the lockstep wait's quiet part
  (:mod:`hil.recording.quiet_window`).
* :mod:`hil.recording.run_summary`: the ``"run"`` metadata record of a trial.
* :mod:`hil.recording.errors`: the errors (all :class:`kernel.errors.BenchError`).
"""

from hil.recording.errors import (
    RecorderClosedError,
    RecordingError,
    RecordingExistsError,
    RecordingFormatError,
    RecordingNotFoundError,
    RecordingReadError,
    RecordingWriteError,
    RecordMismatchError,
)
from hil.recording.reader import (
    LOG_TIME,
    NO_CYCLE,
    RecordedAttachment,
    Recording,
    Table,
    read_recording,
)
from hil.recording.schemas import (
    CYCLE_TOPIC,
    FRAMES_TOPIC,
    TOPICS,
    TRUTH_TOPIC,
    CanFrame,
    ControllerCycle,
    Direction,
    DriveTruth,
    Record,
    frame_from_message,
)
from hil.recording.writer import Recorder, RecorderStats

__all__ = [
    "CYCLE_TOPIC",
    "FRAMES_TOPIC",
    "LOG_TIME",
    "NO_CYCLE",
    "TOPICS",
    "TRUTH_TOPIC",
    "CanFrame",
    "ControllerCycle",
    "Direction",
    "DriveTruth",
    "Record",
    "RecordMismatchError",
    "RecordedAttachment",
    "Recorder",
    "RecorderClosedError",
    "RecorderStats",
    "Recording",
    "RecordingError",
    "RecordingExistsError",
    "RecordingFormatError",
    "RecordingNotFoundError",
    "RecordingReadError",
    "RecordingWriteError",
    "Table",
    "frame_from_message",
    "read_recording",
]
