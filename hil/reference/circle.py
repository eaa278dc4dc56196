"""A circle traced by two axes at a constant feed, with a smooth start and stop (001).

001 (Rafan et al., "Contour error analysis of precise positioning for ball screw driven stage
using friction model feedforward", Procedia CIRP 26, 2015) drives X with a cosine and Y with a
sine of 30 mm amplitude at feeds of 2, 3 and 4 mm/s. Here the angle theta(t) runs from
``start_angle`` through ``revolutions`` turns; its rate rises from 0 to w = feed / R over
``ramp`` seconds with a raised cosine (w (1 - cos(pi t / ramp)) / 2), stays at w, and falls
back to 0 over the last ``ramp`` seconds, so both axes start and end at rest with a continuous
acceleration. The circle's centre is placed so that the path starts at the drives' position 0:

    X = R (cos theta - cos theta0),   Y = R (sin theta - sin theta0)

X reverses at theta = 0 and 180 deg, Y at 90 and 270 deg (the quadrant points).
"""

from __future__ import annotations

import math

from hil.reference.base import Reference, ReferenceSample
from kernel.errors import ConfigError
from kernel.params import check_number

_OWNER = "CirclePath"

__all__ = ["CircleAxis", "CirclePath"]


class CirclePath:
    """The angle profile and the centre of the circle; :meth:`axis` gives each axis' reference.

    :param radius: R [m] (> 0).
    :param feed: the path velocity R w [m/s] (> 0) between the ramps.
    :param revolutions: turns of the whole path, ramps included (> 0).
    :param start_angle: theta0 [rad].
    :param ramp: the rise (and fall) time of the angular rate [s] (>= 0; 0: a step in velocity).
    """

    def __init__(
        self,
        radius: float,
        feed: float,
        revolutions: float = 1.0,
        start_angle: float = 0.0,
        ramp: float = 0.0,
    ) -> None:
        self.radius = check_number(_OWNER, "radius", radius, "m", above=0.0)
        self.feed = check_number(_OWNER, "feed", feed, "m/s", above=0.0)
        turns = check_number(_OWNER, "revolutions", revolutions, "", above=0.0)
        self.start_angle = check_number(_OWNER, "start_angle", start_angle, "rad")
        self.ramp = check_number(_OWNER, "ramp", ramp, "s", at_least=0.0)
        self.rate = self.feed / self.radius  # w [rad/s]
        self.sweep = 2.0 * math.pi * turns  # the whole angle [rad]
        ramp_angle = self.rate * self.ramp  # both ramps together
        if ramp_angle > self.sweep:
            raise ConfigError(
                _OWNER, "ramp", f"ramps that fit the {turns:g} revolutions: at most "
                f"{self.sweep / self.rate:.6g} s, got {self.ramp:g} s",
            )  # fmt: skip
        self.cruise = (self.sweep - ramp_angle) / self.rate  # [s] at w
        self.duration = self.cruise + 2.0 * self.ramp
        self.centre = (-self.radius * math.cos(start_angle), -self.radius * math.sin(start_angle))

    def angle(self, t: float) -> tuple[float, float, float]:
        """theta [rad], its rate [rad/s] and its acceleration [rad/s^2] at ``t`` [s] (held at
        the ends outside 0..duration)."""
        w, ramp = self.rate, self.ramp
        t = min(max(t, 0.0), self.duration)
        if t < ramp:
            u = math.pi * t / ramp
            return (
                self.start_angle + w * (t - ramp * math.sin(u) / math.pi) / 2.0,
                w * (1.0 - math.cos(u)) / 2.0,
                w * math.pi * math.sin(u) / (2.0 * ramp),
            )
        if t <= ramp + self.cruise:
            return self.start_angle + w * (t - ramp / 2.0), w, 0.0
        end, rate, acc = self.angle(self.duration - t)  # the stop mirrors the start
        return self.start_angle + self.sweep - (end - self.start_angle), rate, -acc

    def axis(self, index: int) -> CircleAxis:
        """The reference of axis ``index``: 0 for X (cosine), 1 for Y (sine)."""
        if index not in (0, 1):
            raise ConfigError(_OWNER, "axes", f"two axes (X: cosine, Y: sine), got axis {index}")
        return CircleAxis(self, index)


class CircleAxis(Reference):
    """One axis of a :class:`CirclePath`: X = R (cos theta - cos theta0) or the sine for Y."""

    __slots__ = ("index", "path")

    def __init__(self, path: CirclePath, index: int) -> None:
        self.path = path
        self.index = index

    @property
    def duration(self) -> float:
        return self.path.duration

    def sample(self, t: float) -> ReferenceSample:
        """Position [m], velocity [m/s], acceleration [m/s^2] of this axis at ``t`` [s]."""
        path = self.path
        theta, rate, acc = path.angle(t)
        if t < 0.0 or t > path.duration:
            rate = acc = 0.0
        r = path.radius
        c, s = math.cos(theta), math.sin(theta)
        if self.index == 0:
            return ReferenceSample(
                t, r * c + path.centre[0], -r * s * rate, -r * c * rate * rate - r * s * acc
            )
        return ReferenceSample(
            t, r * s + path.centre[1], r * c * rate, -r * s * rate * rate + r * c * acc
        )

    def largest_acceleration(self, step: float) -> float:
        """R (w^2 + w pi / (2 ramp)) [m/s^2], a bound of |acceleration| whatever ``step``."""
        path = self.path
        ramp_part = path.rate * math.pi / (2.0 * path.ramp) if path.ramp > 0.0 else 0.0
        return path.radius * (path.rate**2 + ramp_part)
