"""The one place where SI values become CiA 402 drive units and back.

SI here means linear equivalents at the nut (m, m/s, N) for a link to a screw axis, and the
motor's own units (rad, rad/s, N m) for the drive's side.

Drive units of this bench: position [counts] (INTEGER32), velocity [counts/s] (INTEGER32),
torque [per mille of the motor rated torque] (INTEGER16 for target/actual values, UNSIGNED16
for the max torque 0x6072), motor rated torque [mN m] (UNSIGNED32), deceleration
[counts/s^2] (UNSIGNED32: 0x6084, 0x6085).

Conversions to drive units round to the nearest integer and are strict: a result outside the
range of the target data type raises :class:`~protocols.errors.UnitRangeError` unless the
caller asks for ``saturate=True`` (the drive's own feedback path, where a real drive saturates
its reported value). Non-finite inputs always raise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocols.datatypes import DataType
from protocols.errors import UnitRangeError

TWO_PI = 2.0 * math.pi


def _to_int(value: float, data_type: DataType, what: str, *, saturate: bool) -> int:
    """Round ``value`` to the nearest integer of ``data_type``; raise or saturate if outside."""
    if not math.isfinite(value):
        raise UnitRangeError(f"{what}: {value!r} is not a finite number")
    low, high = data_type.value_range
    raw = round(value)
    if low <= raw <= high:
        return raw
    if saturate:
        return max(low, min(high, raw))
    raise UnitRangeError(f"{what}: {value!r} is outside {data_type.name} [{low}, {high}]")


def microseconds_to_seconds(value: int) -> float:
    """A CiA 301 time in [us] (e.g. 0x1006 communication cycle period) -> [s]."""
    if value < 0:
        raise UnitRangeError(f"time must be >= 0 us, got {value}")
    return value * 1e-6


def seconds_to_microseconds(value: float) -> int:
    """[s] -> a CiA 301 time in [us] (UNSIGNED32, e.g. 0x1006), rounded to the microsecond."""
    return _to_int(value * 1e6, DataType.UNSIGNED32, "time", saturate=False)


def milliseconds_to_seconds(value: int) -> float:
    """A CiA 301 time in [ms] (e.g. 0x1017 heartbeat time, event timers) -> [s]."""
    if value < 0:
        raise UnitRangeError(f"time must be >= 0 ms, got {value}")
    return value * 1e-3


def saturate(raw: int, data_type: DataType) -> int:
    """Clamp an integer into the range of ``data_type`` (for a drive's own reported values)."""
    low, high = data_type.value_range
    return max(low, min(high, raw))


def _check_raw(raw: int, data_type: DataType, what: str) -> int:
    low, high = data_type.value_range
    if not low <= raw <= high:
        raise UnitRangeError(f"{what}: {raw} is outside {data_type.name} [{low}, {high}]")
    return raw


@dataclass(frozen=True)
class DriveScaling:
    """Scaling between SI and the drive units of one axis.

    counts_per_rev: motor encoder resolution [counts/rev], > 0;
    rated_torque: motor rated torque [N m], > 0 (the 1000 per mille reference);
    lead: screw lead [m/rev] for linear equivalents, or None for a rotary-only axis;
    polarity: 1, or -1 when the drive's positive direction is the master's negative: every
    signed value (position, velocity, torque, force) changes sign between SI and drive units,
    magnitudes (the max torque 0x6072) do not.
    """

    counts_per_rev: int
    rated_torque: float
    lead: float | None = None
    polarity: int = 1

    @classmethod
    def from_objects(
        cls,
        encoder_increments: int,
        rated_torque_mnm: int,
        lead: float | None = None,
        polarity: int = 1,
    ) -> DriveScaling:
        """The scaling a master reads from a drive: 0x608F:1 [counts/rev], 0x6076 [mN m] and
        the lead [m/rev] (0x6092 through :func:`micrometres_to_lead`, or given); the
        polarity is the master's to state."""
        return cls(encoder_increments, rated_torque_mnm / 1000.0, lead, polarity)

    def __post_init__(self) -> None:
        if self.counts_per_rev <= 0:
            raise UnitRangeError(f"counts_per_rev must be > 0, got {self.counts_per_rev}")
        if not (math.isfinite(self.rated_torque) and self.rated_torque > 0.0):
            raise UnitRangeError(f"rated_torque must be > 0 N m, got {self.rated_torque!r}")
        if self.lead is not None and not (math.isfinite(self.lead) and self.lead > 0.0):
            raise UnitRangeError(f"lead must be > 0 m/rev, got {self.lead!r}")
        if self.polarity not in (1, -1):
            raise UnitRangeError(f"polarity must be 1 or -1, got {self.polarity!r}")

    # -- position -------------------------------------------------------------------------
    def angle_to_counts(self, angle: float, *, saturate: bool = False) -> int:
        """Motor angle [rad] -> position [counts] (INTEGER32)."""
        counts = self.polarity * angle * self.counts_per_rev / TWO_PI
        return _to_int(counts, DataType.INTEGER32, "position", saturate=saturate)

    def counts_to_angle(self, counts: int) -> float:
        """Position [counts] (INTEGER32) -> motor angle [rad]."""
        _check_raw(counts, DataType.INTEGER32, "position")
        return self.polarity * counts * TWO_PI / self.counts_per_rev

    def position_to_counts(self, position: float, *, saturate: bool = False) -> int:
        """Linear position at the nut [m] -> position [counts] (needs ``lead``)."""
        return self.angle_to_counts(position * TWO_PI / self._lead(), saturate=saturate)

    def counts_to_position(self, counts: int) -> float:
        """Position [counts] -> linear position at the nut [m] (needs ``lead``)."""
        return self.counts_to_angle(counts) * self._lead() / TWO_PI

    # -- velocity -------------------------------------------------------------------------
    def angular_velocity_to_counts(self, velocity: float, *, saturate: bool = False) -> int:
        """Motor velocity [rad/s] -> velocity [counts/s] (INTEGER32)."""
        cps = self.polarity * velocity * self.counts_per_rev / TWO_PI
        return _to_int(cps, DataType.INTEGER32, "velocity", saturate=saturate)

    def counts_to_angular_velocity(self, counts_per_second: int) -> float:
        """Velocity [counts/s] -> motor velocity [rad/s]."""
        _check_raw(counts_per_second, DataType.INTEGER32, "velocity")
        return self.polarity * counts_per_second * TWO_PI / self.counts_per_rev

    def angular_acceleration_to_counts(self, acceleration: float, *, saturate: bool = False) -> int:
        """Motor deceleration magnitude [rad/s^2] -> [counts/s^2] (UNSIGNED32: 0x6084, 0x6085)."""
        cps2 = acceleration * self.counts_per_rev / TWO_PI
        return _to_int(cps2, DataType.UNSIGNED32, "acceleration", saturate=saturate)

    def counts_to_angular_acceleration(self, counts_per_second_squared: int) -> float:
        """[counts/s^2] (UNSIGNED32: 0x6084, 0x6085) -> motor acceleration [rad/s^2]."""
        _check_raw(counts_per_second_squared, DataType.UNSIGNED32, "acceleration")
        return counts_per_second_squared * TWO_PI / self.counts_per_rev

    def linear_velocity_to_counts(self, velocity: float, *, saturate: bool = False) -> int:
        """Linear velocity at the nut [m/s] -> velocity [counts/s] (needs ``lead``)."""
        return self.angular_velocity_to_counts(velocity * TWO_PI / self._lead(), saturate=saturate)

    def counts_to_linear_velocity(self, counts_per_second: int) -> float:
        """Velocity [counts/s] -> linear velocity at the nut [m/s] (needs ``lead``)."""
        return self.counts_to_angular_velocity(counts_per_second) * self._lead() / TWO_PI

    # -- torque ---------------------------------------------------------------------------
    def torque_to_permille(self, torque: float, *, saturate: bool = False) -> int:
        """Torque [N m] -> per mille of rated torque (INTEGER16: 0x6071, 0x6074, 0x6077)."""
        permille = self.polarity * torque * 1000.0 / self.rated_torque
        return _to_int(permille, DataType.INTEGER16, "torque", saturate=saturate)

    def permille_to_torque(self, permille: int) -> float:
        """Per mille of rated torque (INTEGER16) -> torque [N m]."""
        _check_raw(permille, DataType.INTEGER16, "torque")
        return self.polarity * permille * self.rated_torque / 1000.0

    def max_torque_to_permille(self, torque: float, *, saturate: bool = False) -> int:
        """Torque magnitude [N m] -> per mille of rated torque (UNSIGNED16: 0x6072)."""
        permille = torque * 1000.0 / self.rated_torque
        return _to_int(permille, DataType.UNSIGNED16, "max torque", saturate=saturate)

    def permille_to_max_torque(self, permille: int) -> float:
        """Per mille of rated torque (UNSIGNED16: 0x6072) -> torque magnitude [N m]."""
        _check_raw(permille, DataType.UNSIGNED16, "max torque")
        return permille * self.rated_torque / 1000.0

    # -- force at the nut (linear equivalents of the motor torque, need ``lead``) ---------------
    def force_to_torque(self, force: float) -> float:
        """Force at the nut [N] -> motor torque [N m]: F lead / 2 pi (a lossless screw)."""
        return force * (self._lead() / TWO_PI)

    def torque_to_force(self, torque: float) -> float:
        """Motor torque [N m] -> force at the nut [N]."""
        return torque * (TWO_PI / self._lead())

    def force_to_permille(self, force: float, *, saturate: bool = False) -> int:
        """Force at the nut [N] -> per mille of rated torque (INTEGER16: 0x6071)."""
        return self.torque_to_permille(self.force_to_torque(force), saturate=saturate)

    def permille_to_force(self, permille: int) -> float:
        """Per mille of rated torque (INTEGER16: 0x6077) -> force at the nut [N]."""
        return self.torque_to_force(self.permille_to_torque(permille))

    def permille_to_max_force(self, permille: int) -> float:
        """Max torque 0x6072 [per mille, UNSIGNED16] -> force magnitude at the nut [N]."""
        return self.torque_to_force(self.permille_to_max_torque(permille))

    def feedback_factors(self) -> tuple[float, float, float]:
        """What one unit of each cyclic feedback value is in SI at the nut: position [m per
        count], velocity [m/s per count/s], torque actual [N per per mille]. A master decodes
        a cycle's feedback as value times factor (one multiplication on the hot path)."""
        return (
            self.counts_to_position(1),
            self.counts_to_linear_velocity(1),
            self.permille_to_force(1),
        )

    def rated_torque_millinewton_metres(self) -> int:
        """The rated torque as object 0x6076 holds it [mN m] (UNSIGNED32)."""
        return _to_int(
            self.rated_torque * 1000.0, DataType.UNSIGNED32, "rated torque", saturate=False
        )

    def _lead(self) -> float:
        if self.lead is None:
            raise UnitRangeError("a linear conversion needs the screw lead [m/rev]")
        return self.lead


def lead_to_micrometres(lead: float) -> int:
    """Screw lead [m/rev] -> feed constant 0x6092:1 [um per revolution] (UNSIGNED32)."""
    return _to_int(lead * 1e6, DataType.UNSIGNED32, "feed constant", saturate=False)


def micrometres_to_lead(feed: int, revolutions: int = 1) -> float:
    """Feed constant 0x6092 (feed [um], driving shaft revolutions) -> lead [m/rev]."""
    _check_raw(feed, DataType.UNSIGNED32, "feed constant")
    if revolutions <= 0:
        raise UnitRangeError(
            f"feed constant: driving shaft revolutions must be > 0, got {revolutions}"
        )
    return feed * 1e-6 / revolutions
