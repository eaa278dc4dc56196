"""How the emulated drive stops its axis by itself in CST: a velocity ramp to zero, followed by
an internal velocity loop, and the standstill that ends the stop.

A CST drive gets torque, not velocity, from its master; to carry out a quick stop (0x605A), a
fault reaction (0x605E) or a stop at a software position limit it closes a velocity loop of its
own for the time of the stop. Its reference starts at the measured velocity and goes to zero at
the ramp's deceleration (0x6084 or 0x6085, or at once for the "current limit" options); the
torque is the inertia times the ramp's deceleration (feedforward) plus a proportional term on
the velocity error, bounded by the max torque 0x6072; while the ramp runs it only ever brakes
(no torque along the motion: friction that stops the axis faster than the ramp is let do so,
and a compliant load that swings the motor back is not pushed further). The loop is tuned to
the inertia the drive moves (:attr:`~drive_emulator.axis.EmulatedAxis.inertia`, what a drive's
autotuning finds), with a crossover well below the cycle rate so that one cycle of delay leaves
it stable.

Standstill is judged with a deadband, on the encoder: within the time 0x6070 the axis moved no
more than 0x606F times that time (and at least one count), never ``velocity == 0`` (a tacho's
noise and offset never give exactly zero). All values here are SI: rad/s, rad/s^2, N m, s.
"""

from __future__ import annotations

import math
from collections import deque

SPEED_CYCLES = 4
"""Cycles over which the encoder's own speed is taken (the cross-check of the velocity)."""
MAX_CROSSOVER = 200.0
"""Crossover of the stop's velocity loop at most [rad/s] (32 Hz)."""
CROSSOVER_TIMES_PERIOD = 0.2
"""Crossover times cycle period at most: the loop has about one cycle of delay."""


class StopRamp:
    """The velocity loop of one stop: reference from ``velocity`` [rad/s] down to zero at
    ``deceleration`` [rad/s^2] (math.inf: zero at once) on an axis of ``inertia`` [kg m^2]."""

    def __init__(self, inertia: float, velocity: float, deceleration: float) -> None:
        if not (inertia > 0.0 and deceleration > 0.0):
            raise ValueError(
                f"stop ramp needs inertia and deceleration > 0, got {inertia}, {deceleration}"
            )
        self.inertia = inertia
        self.deceleration = deceleration
        self.reference = velocity if math.isfinite(deceleration) else 0.0
        """Velocity reference [rad/s] of the cycle last commanded."""
        self.cycles = 0
        """Cycles commanded so far."""

    @property
    def ramp_done(self) -> bool:
        """True once the reference is zero (the loop then holds standstill)."""
        return self.reference == 0.0

    def torque(self, velocity: float, period: float, limit: float) -> float:
        """Torque [N m] for the coming cycle of ``period`` [s], the axis at ``velocity``
        [rad/s]; bounded by +-``limit`` [N m]."""
        self.cycles += 1
        reference = self.reference
        step = self.deceleration * period
        feedforward = 0.0
        if abs(reference) > step:
            direction = 1.0 if reference > 0.0 else -1.0
            reference -= direction * step
            feedforward = -direction * self.deceleration * self.inertia
        else:
            reference = 0.0
        self.reference = reference
        crossover = min(MAX_CROSSOVER, CROSSOVER_TIMES_PERIOD / period)
        torque = feedforward + self.inertia * crossover * (reference - velocity)
        if reference != 0.0 and torque * velocity > 0.0:
            torque = 0.0  # while the ramp runs the drive only brakes, never pushes the axis on
        return max(-limit, min(limit, torque))


def braking_distance(velocity: float, deceleration: float, period: float) -> float:
    """Distance [rad] the axis travels from ``velocity`` [rad/s] (its magnitude) before it stands
    still, braking at ``deceleration`` [rad/s^2] after two cycles of ``period`` [s] (the cycle
    that detects the need and the command latency)."""
    speed = abs(velocity)
    return speed * speed / (2.0 * deceleration) + 2.0 * speed * period


class MotionWindow:
    """The encoder positions [counts] of the last cycles: how far the axis moved within a
    window. A tacho's noise and its offset estimate (which a hard stop disturbs for seconds)
    make its velocity a poor judge of standstill; the encoder is exact to a count."""

    def __init__(self) -> None:
        self._positions: deque[int] = deque(maxlen=1)
        self._window = 1

    def add(self, position: int, cycles: int) -> None:
        """The position at the end of a cycle, the window being ``cycles`` cycles long."""
        size = max(cycles, SPEED_CYCLES) + 1
        if self._positions.maxlen != size:
            self._positions = deque(self._positions, maxlen=size)
        self._positions.append(position)
        self._window = cycles

    def moved(self) -> int:
        """Counts moved over the window (or as much of it as was seen)."""
        positions = self._positions
        if not positions:
            return 0
        first = max(0, len(positions) - 1 - self._window)
        return positions[-1] - positions[first]

    def speed(self) -> tuple[int, int]:
        """(counts moved, cycles) over the last :data:`SPEED_CYCLES` cycles (fewer at first)."""
        positions = self._positions
        cycles = min(SPEED_CYCLES, len(positions) - 1)
        if cycles <= 0:
            return 0, 0
        return positions[-1] - positions[-1 - cycles], cycles


def allowed_counts(threshold: int, window: float) -> float:
    """Counts the axis may move within ``window`` [s] and still stand: the velocity threshold
    0x606F [counts/s] times the window, at least one count (the encoder's quantization)."""
    return max(1.0, threshold * window)
