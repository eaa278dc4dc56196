"""No feedback, and feedback switched off in time windows: the controllers of identification.

:class:`OpenLoop` is the ``open-loop`` controller kind: it puts out no force, so a trial's
command is its feedforward and its excitation alone (002 5.2 and 6.3: force ramps and a
force chirp without position feedback). :class:`GatedController` switches any controller off
in given windows (its output 0 there, its state reset), so that a closed-loop trial can hold
the axis at rest, leave it to an open-loop force ramp, and take it back: when a window ends
the error the axis has at that instant is faded out over ``return_time`` with a raised cosine
(a bumpless transfer), so the controller brings the axis back smoothly instead of with a
step of k e.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hil.control.base import FeedbackController, TransferFunction
from hil.control.lti import check_sample_time
from kernel.errors import ConfigError
from kernel.params import check_number


class OpenLoop(FeedbackController):
    """A controller that puts out 0 N whatever the error (C(s) = 0)."""

    def __init__(self, h: float) -> None:
        self.h = check_sample_time("OpenLoop", h)

    def step(self, error: float, velocity_error: float | None = None) -> float:
        return 0.0

    def reset(self) -> None:
        return None

    def continuous_tf(self) -> TransferFunction:
        return (0.0,), (1.0,)

    def discrete_tf(self) -> TransferFunction:
        return (0.0,), (1.0,)


class GatedController(FeedbackController):
    """``inner`` except in ``windows`` [(start, end), s] of the cycle times k h, where it
    puts out 0 (and is reset at the window's start); after a window the error it had at its
    end, e0, is faded out: the inner controller sees e - e0 w(tau) (and the velocity error
    less e0 w'(tau)), w = (1 + cos(pi tau / T)) / 2 over T = ``return_time`` [s]."""

    def __init__(
        self, inner: FeedbackController, windows: Sequence[tuple[float, float]],
        return_time: float = 1.0,
    ) -> None:  # fmt: skip
        self.inner = inner
        self.h = inner.h
        self.uses_velocity_error = inner.uses_velocity_error
        for start, end in windows:
            if not end > start:
                raise ConfigError("GatedController", "windows", f"start < end, got {start, end}")
        self.windows = tuple(sorted((float(a), float(b)) for a, b in windows))
        self.return_time = check_number(
            "GatedController", "return_time", return_time, "s", above=0.0
        )
        self._k = 0
        self._window = 0  # index of the next window
        self._open = False
        self._fade_start = -math.inf
        self._e0 = 0.0

    def step(self, error: float, velocity_error: float | None = None) -> float:
        t = self._k * self.h
        self._k += 1
        windows = self.windows
        if self._window < len(windows) and t >= windows[self._window][0]:
            end = windows[self._window][1]
            if t < end:
                if not self._open:
                    self._open = True
                    self.inner.reset()
                self._e0 = error
                return 0.0
            self._window += 1
        if self._open:  # the window just ended: fade its error out
            self._open = False
            self._fade_start = t
        tau = t - self._fade_start
        if tau < self.return_time:
            phase = math.pi * tau / self.return_time
            error -= self._e0 * 0.5 * (1.0 + math.cos(phase))
            if velocity_error is not None:
                velocity_error += self._e0 * 0.5 * math.pi / self.return_time * math.sin(phase)
        return self.inner.step(error, velocity_error)

    def reset(self) -> None:
        self.inner.reset()
        self._k = 0
        self._window = 0
        self._open = False
        self._fade_start = -math.inf
        self._e0 = 0.0

    def continuous_tf(self) -> TransferFunction:
        return self.inner.continuous_tf()

    def discrete_tf(self) -> TransferFunction:
        return self.inner.discrete_tf()
