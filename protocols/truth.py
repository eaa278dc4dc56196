"""The emulated drive's ground truth, declared once, as both ends read it.

An emulated axis reports an :class:`AxisTruth` at the end of every drive cycle: what no real
drive can tell (true positions and velocities, the true friction force, the applied force with
ripple). The drive streams one :class:`DriveTruth` (the axis truth and the node id) per node
and cycle to the trial runner over a local stream socket (``hil drive --truth-socket PATH``),
which records it on ``/drive/truth``. On the stream a record is a msgpack array of its field
values in declaration order (:func:`encode`, :class:`TruthDecoder`).
"""

from __future__ import annotations

import operator
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Final

import msgpack

from protocols.records import fields_of, integer, quantity, record_decoder

__all__ = ["AxisTruth", "DriveTruth", "TruthDecoder", "drive_truth", "encode"]


@dataclass(frozen=True, slots=True, kw_only=True)
class AxisTruth:
    """Ground truth of one emulated axis at the end of a drive cycle, SI; linear equivalents at
    the nut (motor position = angle * lead / 2 pi). Never visible to the controller over CAN.
    ``cycle`` counts the axis' cycles from 0 (-1 before the first, a state never streamed)."""

    cycle: int = integer("drive cycle index", minimum=0)
    t: float = quantity("s", "drive time since the start of the trial")
    motor_position: float = quantity("m", "motor position, linear equivalent")
    motor_velocity: float = quantity("m/s", "motor velocity, linear equivalent")
    load_position: float = quantity("m", "load position")
    load_velocity: float = quantity("m/s", "load velocity")
    friction_force: float = quantity("N", "friction force of the plant (ground truth)")
    applied_force: float = quantity("N", "force the actuator applied")
    commanded_torque: float = quantity("N m", "torque the drive was commanded")


@dataclass(frozen=True, slots=True, kw_only=True)
class DriveTruth(AxisTruth):
    """One drive cycle of the emulated plant as recorded: the axis truth and the drive it
    belongs to."""

    node_id: int = integer("CANopen node id of the drive", minimum=1, maximum=127)


_AXIS_FIELDS: Final = tuple(f.name for f in fields_of(AxisTruth))
_AXIS_VALUES: Final = operator.attrgetter(*_AXIS_FIELDS)
# a DriveTruth is an AxisTruth and then its node id, in declaration order (the stream's order)
assert tuple(f.name for f in fields_of(DriveTruth)) == (*_AXIS_FIELDS, "node_id")
_FIELDS: Final = len(_AXIS_FIELDS) + 1
_decode: Final = record_decoder(DriveTruth)


def drive_truth(state: AxisTruth, node_id: int) -> DriveTruth:
    """The recorded record of ``state`` from drive ``node_id`` (what :func:`encode` streams)."""
    return DriveTruth(node_id=node_id, **dict(zip(_AXIS_FIELDS, _AXIS_VALUES(state), strict=True)))


def encode(state: AxisTruth, node_id: int) -> bytes:
    """The stream bytes of one :class:`DriveTruth`: ``state``'s values, then ``node_id``."""
    packed: bytes = msgpack.packb((*_AXIS_VALUES(state), node_id), use_bin_type=True)
    return packed


class TruthDecoder:
    """Turns stream bytes back into records; a partial record waits for the rest, a malformed
    one is counted (:attr:`malformed`) and skipped."""

    def __init__(self) -> None:
        self._unpacker = msgpack.Unpacker(raw=False)
        self.malformed = 0

    def feed(self, data: bytes) -> Iterator[DriveTruth]:
        """The complete records that ``data`` finishes."""
        self._unpacker.feed(data)
        for item in self._unpacker:
            if not (isinstance(item, list) and len(item) == _FIELDS):
                self.malformed += 1
                continue
            try:
                yield _decode(item)
            except (TypeError, ValueError):
                self.malformed += 1
