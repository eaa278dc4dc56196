"""How the emulated drive stops its axis by itself in CST: a velocity ramp to zero, followed by
an internal velocity loop, and the standstill that ends the stop.

A CST drive gets torque, not velocity, from its master; to carry out a quick stop (0x605A), a
fault reaction (0x605E) or a stop at a software position limit it closes a velocity loop of its
own for the time of the stop. Its reference starts at the measured velocity and goes to zero at
the ramp's deceleration (0x6084 or 0x6085, or at once for the "current limit" options); the
torque is the inertia times the ramp's deceleration (feedforward) plus a proportional term on
the velocity error, bounded by the max torque 0x6072. The loop is tuned to the inertia the
drive moves (:attr:`~drive_emulator.axis.EmulatedAxis.inertia`, what a drive's autotuning
finds), with a crossover well below the cycle rate so that one cycle of delay leaves it stable.

Standstill is judged with a deadband: the measured velocity within +-0x606F for 0x6070 in a
row, never ``velocity == 0`` (a tacho's noise and offset never give exactly zero). All values
here are SI: rad/s, rad/s^2, N m, s.
"""

from __future__ import annotations

import math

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

    @property
    def ramp_done(self) -> bool:
        """True once the reference is zero (the loop then holds standstill)."""
        return self.reference == 0.0

    def torque(self, velocity: float, period: float, limit: float) -> float:
        """Torque [N m] for the coming cycle of ``period`` [s], the axis at ``velocity``
        [rad/s]; bounded by +-``limit`` [N m]."""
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
        return max(-limit, min(limit, torque))


def braking_distance(velocity: float, deceleration: float, period: float) -> float:
    """Distance [rad] the axis travels from ``velocity`` [rad/s] (its magnitude) before it stands
    still, braking at ``deceleration`` [rad/s^2] after two cycles of ``period`` [s] (the cycle
    that detects the need and the command latency)."""
    speed = abs(velocity)
    return speed * speed / (2.0 * deceleration) + 2.0 * speed * period


class Standstill:
    """Counts how long the measured velocity has stayed inside the deadband."""

    def __init__(self) -> None:
        self._inside = 0.0  # [s] in a row within the deadband

    def reset(self) -> None:
        """Start counting again (a new stop)."""
        self._inside = 0.0

    def update(self, velocity: float, threshold: float, window: float, period: float) -> bool:
        """One cycle of ``period`` [s] ending at ``velocity`` [rad/s]: True once |velocity| <=
        ``threshold`` [rad/s] for at least ``window`` [s] (and this cycle)."""
        if abs(velocity) <= threshold:
            self._inside += period
        else:
            self._inside = 0.0
        return self._inside > 0.0 and self._inside >= window - 1e-9
