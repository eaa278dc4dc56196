"""What one drive's frames say, decoded as they are recorded: PDO signals, EMCY, state changes.

:class:`FrameDecoder` reads the frames of a recording (or of a CAN log) in bus order and gives

* one :class:`~hil.recording.schemas.PdoSignals` per SYNC period (the period's PDO frames with
  the values they carry, each signal held at its latest value), emitted at the next SYNC, at
  a PDO frame of another controller cycle or at :meth:`FrameDecoder.finish`, with the log
  time of the period's last PDO frame;
* a :class:`~hil.recording.log_topic.LogEntry` per EMCY frame of the drive and per change of
  its CiA 402 power state, seen in the statusword of a TPDO or of an SDO upload (the link reads
  it by SDO while it enables the drive);
* the values of the expedited SDO transfers it saw (:attr:`FrameDecoder.sdo_values`), from
  which it takes the drive's scaling (0x608F:1 encoder increments, 0x6076 rated torque, 0x6092
  feed constant, as :meth:`hil.link.cia402.CiA402Link.connect` reads them) unless it was given
  one: drive units become SI through :class:`protocols.units.DriveScaling` only.

The PDO layouts come from the caller (the link's mappings, or a plan typed by the shipped
dictionary), by COB-ID.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Final

from hil.recording.log_topic import (
    LOG_TOPIC,
    LogEntry,
    emcy_entry,
    power_state,
    state_change_entry,
)
from hil.recording.schemas import PDO_TOPIC, CanFrame, PdoSignals
from protocols import codec, units
from protocols.cia402 import PowerState
from protocols.codec import PdoMapping
from protocols.errors import DecodeError, UnitRangeError
from protocols.od import Index
from protocols.units import DriveScaling

__all__ = ["SYNC_ID", "Derived", "FrameDecoder", "FrameDecoders"]

SYNC_ID: Final = 0x080
Derived = tuple[str, int, PdoSignals | LogEntry]
"""A record the frames gave: (topic, log time [ns], record)."""

_SIGNALS: Final[dict[int, str]] = {
    Index.STATUSWORD: "statusword",
    Index.CONTROLWORD: "controlword",
    Index.ERROR_CODE: "error_code",
    Index.POSITION_ACTUAL_VALUE: "position_raw",
    Index.VELOCITY_ACTUAL_VALUE: "velocity_raw",
    Index.TORQUE_ACTUAL_VALUE: "torque_raw",
    Index.TARGET_TORQUE: "target_torque_raw",
}
"""Object -> the signal it is; other mapped objects are skipped."""
_NAN: Final = math.nan


class FrameDecoder:
    """Decode the frames of drive ``node_id``.

    :param node_id: the drive's CANopen node id.
    :param pdos: COB-ID -> mapping of each PDO of the plan (RPDOs and TPDOs).
    :param scaling: the drive's scaling; by default taken from the SDO transfers seen.
    """

    def __init__(
        self, node_id: int, pdos: Mapping[int, PdoMapping], scaling: DriveScaling | None = None
    ) -> None:
        self.node_id = codec.check_node_id(node_id)
        self.scaling = scaling
        self.sdo_values: dict[tuple[int, int], int] = {}
        self._sdo_seen = False  # SDO values came since the scaling was last looked for
        self._to_si: tuple[float, float, float] | None = None  # feedback_factors, once known
        self._layouts = {cob: _layout(m) for cob, m in pdos.items()}
        self._values: dict[str, int] = {}
        self._pending = False  # a PDO frame came since the last record
        self._time = 0
        self._cycle: int | None = None
        self._state: PowerState | None = None
        self._statusword_seen: int | None = None  # the last one looked at
        self._out: list[Derived] = []
        handlers: dict[int, Callable[[int, CanFrame], None]] = {SYNC_ID: self._sync}
        handlers.update(dict.fromkeys(self._layouts, self._pdo))
        handlers[codec.cob_id(codec.Function.EMCY, node_id)] = self._emcy
        handlers[codec.cob_id(codec.Function.SDO_TX, node_id)] = self._sdo_response
        handlers[codec.cob_id(codec.Function.SDO_RX, node_id)] = self._sdo_request
        self._handlers = handlers

    def frame(self, log_time: int, frame: CanFrame) -> list[Derived] | None:
        """The records this frame completes (None if none), in time order."""
        handler = self._handlers.get(frame.id)
        if handler is None or frame.extended or frame.remote:
            return None
        handler(log_time, frame)
        if not self._out:
            return None
        out, self._out = self._out, []
        return out

    def finish(self) -> list[Derived]:
        """What is still pending at the end of the frames (the last period's signals)."""
        self._flush()
        out, self._out = self._out, []
        return out

    # -- frames ---------------------------------------------------------------------------

    def _sync(self, log_time: int, frame: CanFrame) -> None:
        self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        self._pending = False
        self._out.append((PDO_TOPIC, self._time, self._signals()))

    def _pdo(self, log_time: int, frame: CanFrame) -> None:
        layout, names, at_statusword = self._layouts[frame.id]
        try:
            values = layout.unpack(frame.data)
        except Exception:  # struct.error: a frame of another length is no PDO of the plan
            return
        if self._pending and frame.cycle != self._cycle:
            self._flush()  # the cycles ended (or began) without a SYNC between
        self._values.update(zip(names, values, strict=True))  # no signal: key ""
        if at_statusword >= 0:
            self._statusword(log_time, values[at_statusword])
        self._pending = True
        self._time = log_time
        self._cycle = frame.cycle

    def _signals(self) -> PdoSignals:
        v = self._values
        position, velocity = v.get("position_raw", _NAN), v.get("velocity_raw", _NAN)
        torque, target = v.get("torque_raw", _NAN), v.get("target_torque_raw", _NAN)
        to_m, to_m_per_s, to_n = self._factors()
        return PdoSignals(
            cycle=self._cycle,
            node_id=self.node_id,
            statusword=v.get("statusword"),
            controlword=v.get("controlword"),
            error_code=v.get("error_code"),
            position_raw=float(position),
            velocity_raw=float(velocity),
            torque_raw=float(torque),
            target_torque_raw=float(target),
            position=position * to_m,
            velocity=velocity * to_m_per_s,
            force=torque * to_n,
            target_force=target * to_n,
        )

    def _statusword(self, log_time: int, statusword: int) -> None:
        if statusword == self._statusword_seen:
            return  # the same word codes the same state: no change
        self._statusword_seen = statusword
        entry = state_change_entry(log_time, self.node_id, self._state, statusword)
        if entry is not None:
            self._state = power_state(statusword)
            self._out.append((LOG_TOPIC, log_time, entry))

    def _emcy(self, log_time: int, frame: CanFrame) -> None:
        entry = emcy_entry(log_time, self.node_id, frame.data)
        if entry is not None:
            self._out.append((LOG_TOPIC, log_time, entry))

    def _sdo_response(self, log_time: int, frame: CanFrame) -> None:
        try:
            response = codec.decode_sdo_response(frame.data)
        except DecodeError:
            return
        if isinstance(response, codec.InitiateUploadResponse) and response.expedited:
            value = int.from_bytes(response.data, "little")
            self.sdo_values[(response.index, response.subindex)] = value
            self._sdo_seen = True
            if (response.index, response.subindex) == (Index.STATUSWORD, 0):
                self._statusword(log_time, value)

    def _sdo_request(self, log_time: int, frame: CanFrame) -> None:
        try:
            request = codec.decode_sdo_request(frame.data)
        except DecodeError:
            return
        if isinstance(request, codec.InitiateDownloadRequest) and request.expedited:
            value = int.from_bytes(request.data, "little")
            self.sdo_values[(request.index, request.subindex)] = value
            self._sdo_seen = True

    def _factors(self) -> tuple[float, float, float]:
        """SI per drive unit of position, velocity, torque (NaN while the scaling is unknown):
        the given scaling's, else the one the SDO transfers seen give."""
        if self._to_si is None:
            if self.scaling is None and self._sdo_seen:
                self._sdo_seen = False
                self.scaling = scaling_from_sdo(self.sdo_values)
            if self.scaling is None:
                return (_NAN, _NAN, _NAN)
            self._to_si = self.scaling.feedback_factors()
        return self._to_si


def _layout(mapping: PdoMapping) -> tuple[struct.Struct, tuple[str, ...], int]:
    """A PDO's unpacking: its struct (dummy entries skipped as pad bytes), the signal of each
    mapped object that carries a value ("" for none) and where the statusword is (-1 if it is
    not mapped)."""
    names = tuple(_SIGNALS.get(o.index, "") for o in codec.carried(mapping))
    at_statusword = names.index("statusword") if "statusword" in names else -1
    return codec.pdo_struct(mapping), names, at_statusword


class FrameDecoders:
    """The decoders of several drives on one bus as one: each frame goes to every decoder
    (each takes its own node's frames and every SYNC), their records in decoder order."""

    def __init__(self, decoders: Sequence[FrameDecoder]) -> None:
        self.decoders = tuple(decoders)

    def frame(self, log_time: int, frame: CanFrame) -> list[Derived] | None:
        """The records this frame completes (None if none)."""
        out: list[Derived] | None = None
        for decoder in self.decoders:
            got = decoder.frame(log_time, frame)
            if got:
                out = got if out is None else out + got
        return out

    def finish(self) -> list[Derived]:
        """What every decoder still has pending."""
        return [d for decoder in self.decoders for d in decoder.finish()]


def scaling_from_sdo(values: Mapping[tuple[int, int], int]) -> DriveScaling | None:
    """The drive's scaling from SDO values (0x608F:1 counts/rev, 0x6076 rated torque [mN m],
    0x6092:1/2 feed constant), None while one of them is missing or unusable."""
    try:
        increments = values[(Index.POSITION_ENCODER_RESOLUTION, 1)]
        rated = values[(Index.MOTOR_RATED_TORQUE, 0)]
        feed = values[(Index.FEED_CONSTANT, 1)]
        revolutions = values[(Index.FEED_CONSTANT, 2)]
        return DriveScaling.from_objects(
            increments, rated, units.micrometres_to_lead(feed, revolutions)
        )
    except (KeyError, UnitRangeError):
        return None
