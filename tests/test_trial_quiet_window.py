"""The quiet part of a lockstep wait: learnt from the shortest recent answer times."""

from __future__ import annotations

import pytest

from hil.recording.quiet_window import HISTORY, LONGEST, MARGIN, QuietWindow


class Clock:
    def __init__(self) -> None:
        self.now = 10.0

    def __call__(self) -> float:
        return self.now


def _cycle(window: QuietWindow, clock: Clock, answer: float) -> None:
    window.sync_sent()
    clock.now += answer
    window.feedback_arrived()
    clock.now += 50e-6  # the controller, the commands


def test_nothing_is_quiet_until_a_history_is_complete() -> None:
    clock = Clock()
    window = QuietWindow(clock)
    for _ in range(HISTORY - 1):
        _cycle(window, clock, 80e-6)
        window.sync_sent()
        assert not window.quiet()
    assert window.quiet_time == 0.0


def test_the_quiet_part_is_a_margin_below_the_shortest_answer() -> None:
    clock = Clock()
    window = QuietWindow(clock)
    answers = [100e-6] * HISTORY
    answers[17] = 70e-6  # one quick answer sets it
    for answer in answers:
        _cycle(window, clock, answer)
    assert window.quiet_time == pytest.approx(MARGIN * 70e-6)
    window.sync_sent()
    clock.now += MARGIN * 70e-6 - 1e-6
    assert window.quiet()
    clock.now += 2e-6
    assert not window.quiet()


def test_each_history_is_taken_afresh() -> None:
    clock = Clock()
    window = QuietWindow(clock)
    for _ in range(HISTORY):
        _cycle(window, clock, 60e-6)
    for _ in range(HISTORY):
        _cycle(window, clock, 200e-6)  # the drive got slower: the quiet part grows with it
    assert window.quiet_time == pytest.approx(MARGIN * 200e-6)


def test_a_slow_drive_never_makes_the_wait_deaf_for_long() -> None:
    clock = Clock()
    window = QuietWindow(clock)
    for _ in range(HISTORY):
        _cycle(window, clock, 0.2)  # lockstep answers of 200 ms
    assert window.quiet_time == LONGEST


def test_feedback_without_a_sync_teaches_nothing() -> None:
    clock = Clock()
    window = QuietWindow(clock)
    for _ in range(HISTORY):
        window.feedback_arrived()  # no sync_sent: NaN answers
        clock.now += 1e-4
    assert window.quiet_time == 0.0
