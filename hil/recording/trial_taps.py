"""What a trial records and when: every CAN frame, every controller cycle, the drive's truth.

:class:`TrialTaps` sits between a trial's cycle loop and its :class:`~hil.recording.writer.
Recorder`. It taps the frames the controller side sends and receives (:meth:`TrialTaps.tap`,
a :data:`hil.link.port.FrameTap`), takes the emulated drive's ground-truth stream
(:class:`~hil.recording.truth_receiver.TruthReceiver`) and the loop's cycle records. In
lockstep nothing of that is written at once: the loop's wait for the drive's answer does the
writing (:meth:`TrialTaps.idle`, the port's idle hook), so that the recorder's thread seldom
takes the GIL from the loop. In the quiet part of that wait (:class:`~hil.recording.
quiet_window.QuietWindow`: the drive cannot have answered yet) it writes as much as there is,
after that one piece a call, since an answer that arrives waits for the piece in hand.
"""

from __future__ import annotations

import time
from collections import deque

import can

from hil.recording.quiet_window import QuietWindow
from hil.recording.schemas import (
    CYCLE_TOPIC,
    FRAMES_TOPIC,
    TRUTH_TOPIC,
    ControllerCycle,
    Direction,
    frame_from_message,
)
from hil.recording.truth_receiver import TruthReceiver
from hil.recording.writer import Recorder
from protocols.truth import DriveTruth

__all__ = ["TrialTaps"]

NO_CYCLE = -1
"""The cycle of frames outside the cyclic exchange (set-up, shut-down)."""


class TrialTaps:
    """The recording side of one trial's loop.

    :param recorder: where the records go.
    :param deferred: write in the loop's waits (lockstep) instead of at once (real time).
    :param truth: listen for an emulated drive's ground-truth stream on :attr:`truth_socket`.
    """

    def __init__(self, recorder: Recorder, *, deferred: bool, truth: bool) -> None:
        self.recorder = recorder
        self.deferred = deferred
        self.quiet = QuietWindow()
        self._cycle = NO_CYCLE  # the cycle that frames belong to
        self._frames: deque[tuple[can.Message, bool, int]] = deque()  # tapped, not recorded
        self._receiver = TruthReceiver(self._on_truth, deferred=deferred) if truth else None
        self.cycles_recorded = 0
        """Cycles with a recorded controller cycle (1 + the last one's index)."""

    @property
    def truth_socket(self) -> str | None:
        """The Unix socket the emulated drive streams its truth to (None without truth)."""
        return None if self._receiver is None else self._receiver.path

    @property
    def truth_records(self) -> int:
        """Ground-truth records received so far."""
        return 0 if self._receiver is None else self._receiver.records

    @property
    def truth_malformed(self) -> int:
        """Ground-truth records that arrived broken and were skipped."""
        return 0 if self._receiver is None else self._receiver.malformed

    # -- the loop's hooks -----------------------------------------------------------------

    def tap(self, msg: can.Message, sent: bool) -> None:
        """Every frame, ``sent`` by this side or received: kept (cheaply) to be recorded while
        waiting, or recorded now."""
        self._frames.append((msg, sent, self._cycle))
        if not self.deferred:
            self.record_frames()

    def cycle_starting(self, index: int) -> None:
        """Cycle ``index``'s SYNC goes out now: its frames and its quiet part begin."""
        self._cycle = index
        self.quiet.sync_sent()

    def feedback_arrived(self) -> None:
        """This cycle's fresh feedback was picked up (an answer time for the quiet window)."""
        self.quiet.feedback_arrived()

    def cycles_ended(self) -> None:
        """The cyclic exchange is over: the frames from now on belong to no cycle."""
        self._cycle = NO_CYCLE

    def record_cycle(self, record: ControllerCycle) -> None:
        """Queue one controller cycle (log time: now)."""
        self.recorder.record(CYCLE_TOPIC, time.time_ns(), record)
        self.cycles_recorded = max(self.cycles_recorded, record.cycle + 1)

    def idle(self) -> bool:
        """Recording work of a lockstep wait: in its quiet part as much as there is, after
        that one piece; True if there was any."""
        if not self.quiet.quiet():
            return self._record_one()
        worked = False
        while self._record_one():
            worked = True
            if not self.quiet.quiet():
                break
        return worked

    def record_frames(self) -> None:
        """Record every tapped frame."""
        frames, self._frames = self._frames, deque()
        for frame in frames:
            self._record_frame(*frame)

    def close(self, timeout: float) -> None:
        """Wait up to ``timeout`` [s] for the drive to end its truth stream, then hand on every
        record still waiting."""
        self.record_frames()
        if self._receiver is not None:
            self._receiver.close(timeout=timeout)

    # -- pieces ---------------------------------------------------------------------------

    def _record_one(self) -> bool:
        """One piece of recording work, the smallest there is: a tapped frame, else a truth
        record, else a record written to the file; False if there was none."""
        if self._frames:
            self._record_frame(*self._frames.popleft())
            return True
        if self._receiver is not None and self._receiver.pump(1):
            return True
        return self.recorder.write_some(1) > 0

    def _record_frame(self, msg: can.Message, sent: bool, cycle: int) -> None:
        direction = Direction.TX if sent else Direction.RX
        log_time, record = frame_from_message(msg, direction, cycle if cycle >= 0 else None)
        self.recorder.record(FRAMES_TOPIC, log_time, record)

    def _on_truth(self, record: DriveTruth) -> None:
        self.recorder.record(TRUTH_TOPIC, time.time_ns(), record)
