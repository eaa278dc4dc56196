"""SI <-> drive units: exact scaling, rounding, strict range checks."""

from __future__ import annotations

import math

import pytest

from protocols import units
from protocols.datatypes import DataType
from protocols.errors import EncodeError, UnitRangeError
from protocols.units import DriveScaling

S = DriveScaling(counts_per_rev=4096, rated_torque=2.0, lead=0.01)


def test_position() -> None:
    assert S.angle_to_counts(2 * math.pi) == 4096
    assert S.angle_to_counts(-math.pi / 2) == -1024
    assert S.counts_to_angle(2048) == pytest.approx(math.pi)
    assert S.position_to_counts(0.005) == 2048  # half a 10 mm lead
    assert S.counts_to_position(4096) == pytest.approx(0.01)
    assert S.angle_to_counts(0.4 * 2 * math.pi / 4096) == 0  # rounds to nearest
    assert S.angle_to_counts(0.6 * 2 * math.pi / 4096) == 1


def test_velocity() -> None:
    assert S.angular_velocity_to_counts(2 * math.pi) == 4096
    assert S.counts_to_angular_velocity(-4096) == pytest.approx(-2 * math.pi)
    assert S.linear_velocity_to_counts(0.01) == 4096
    assert S.counts_to_linear_velocity(2048) == pytest.approx(0.005)


def test_torque() -> None:
    assert S.torque_to_permille(1.0) == 500
    assert S.torque_to_permille(-2.0) == -1000
    assert S.permille_to_torque(250) == pytest.approx(0.5)
    assert S.max_torque_to_permille(6.0) == 3000
    assert S.permille_to_max_torque(65535) == pytest.approx(131.07)
    assert S.rated_torque_millinewton_metres() == 2000


def test_force_at_the_nut() -> None:
    """F = 2 pi T / lead for a lossless screw; the command path is the torque's, exactly."""
    lead = S.lead
    assert lead is not None
    assert S.force_to_torque(100.0) == 100.0 * (lead / (2 * math.pi))
    assert S.torque_to_force(1.0) == pytest.approx(2 * math.pi / lead)
    assert S.torque_to_force(S.force_to_torque(123.4)) == pytest.approx(123.4, rel=1e-15)
    for force in (0.0, 1.0, -57.3, 300.0):
        assert S.force_to_permille(force) == S.torque_to_permille(S.force_to_torque(force))
    assert S.permille_to_force(500) == pytest.approx(S.torque_to_force(1.0))
    with pytest.raises(UnitRangeError, match="lead"):
        DriveScaling(4096, 2.0).force_to_torque(1.0)


@pytest.mark.parametrize(
    "call",
    [
        lambda: S.force_to_permille(1e9),  # beyond INTEGER16 as a torque
        lambda: S.torque_to_permille(70.0),  # 35000 per mille > INTEGER16
        lambda: S.torque_to_permille(-70.0),
        lambda: S.max_torque_to_permille(-0.1),  # UNSIGNED16
        lambda: S.max_torque_to_permille(200.0),
        lambda: S.angle_to_counts(2 * math.pi * 2**20),  # 2^32 counts
        lambda: S.angular_velocity_to_counts(math.inf),
        lambda: S.torque_to_permille(math.nan),
        lambda: S.permille_to_torque(40000),
        lambda: S.counts_to_angle(2**31),
        lambda: DriveScaling(4096, 2.0).position_to_counts(0.1),  # no lead
        lambda: DriveScaling(0, 2.0),
        lambda: DriveScaling(4096, 0.0),
        lambda: DriveScaling(4096, 1.0, lead=-0.01),
        lambda: units.microseconds_to_seconds(-1),
    ],
)
def test_out_of_range_raises(call: object) -> None:
    with pytest.raises(UnitRangeError):
        call()  # type: ignore[operator]


def test_saturation_only_when_asked() -> None:
    assert S.torque_to_permille(70.0, saturate=True) == 32767
    assert S.torque_to_permille(-70.0, saturate=True) == -32768
    assert S.angular_velocity_to_counts(1e12, saturate=True) == 2**31 - 1
    with pytest.raises(UnitRangeError):
        S.torque_to_permille(math.nan, saturate=True)
    assert units.saturate(2**40, DataType.INTEGER32) == 2**31 - 1
    assert issubclass(UnitRangeError, EncodeError)


def test_times() -> None:
    assert units.microseconds_to_seconds(1000) == pytest.approx(0.001)
    assert units.milliseconds_to_seconds(20) == pytest.approx(0.02)


def test_polarity_changes_the_sign_of_signed_values_only() -> None:
    mirrored = DriveScaling(4096, 2.0, 0.01, polarity=-1)
    assert mirrored.position_to_counts(0.01) == -4096
    assert mirrored.counts_to_position(4096) == pytest.approx(-0.01)
    assert mirrored.linear_velocity_to_counts(0.02) == -8192
    assert mirrored.counts_to_linear_velocity(-8192) == pytest.approx(0.02)
    assert mirrored.torque_to_permille(1.0) == -500 and mirrored.permille_to_torque(-500) == 1.0
    force = 2.0 * math.pi / 0.01  # 1 N m at the motor
    assert mirrored.force_to_permille(force) == -500
    assert mirrored.permille_to_force(-500) == pytest.approx(force)
    assert mirrored.feedback_factors() == tuple(-f for f in S.feedback_factors())
    # magnitudes keep their sign: the max torque 0x6072
    assert mirrored.max_torque_to_permille(1.0) == 500
    assert mirrored.permille_to_max_force(500) == pytest.approx(force)
    with pytest.raises(UnitRangeError, match="polarity"):
        DriveScaling(4096, 2.0, 0.01, polarity=0)
