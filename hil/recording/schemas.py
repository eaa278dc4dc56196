"""The records of a trial recording, their JSON and JSON schemas (one MCAP channel per topic).

Four topics, each with a frozen dataclass for its records, declared once with
:mod:`protocols.records` (kind, unit and meaning per field):

* ``/can/frames`` -- :class:`CanFrame`, one per CAN frame seen on the bus (tx or rx);
* ``/controller/cycle`` -- :class:`ControllerCycle`, one per controller cycle;
* ``/drive/truth`` -- :class:`~protocols.truth.DriveTruth`, one per drive (plant) cycle: the
  emulator's ground truth, as the drive streams it;
* ``/can/pdo`` -- :class:`PdoSignals`, the cyclic PDOs of one SYNC period decoded
  (:mod:`hil.recording.pdo_decoder`), in recordings with frames.

A fifth, ``/log`` (:mod:`hil.recording.log_topic`), holds the trial's events as Foxglove's
``foxglove.Log``.

Messages are JSON objects (MCAP message encoding ``"json"``) described by a JSON schema (schema
encoding ``"jsonschema"``), so Foxglove opens and plots them; both are derived from the field
declarations (:func:`to_json`, :func:`encode_record`, :meth:`TopicSpec.json_schema`), as are the
reader's columns. Units are SI (m, m/s, m/s^2, N, N m, s); the MCAP log time of each message is
an integer in ns (for frames, the frame's timestamp).

JSON has no NaN or infinity: non-finite floats are written as ``null`` and read back as NaN.
The schemas still give such fields a single ``"type": "number"`` (and say so in the
description), because Foxglove's JSON-schema parser accepts one type name per field and
rejects ``["number", "null"]``.
"""

from __future__ import annotations

import json
import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from math import isfinite as _isfinite
from typing import TYPE_CHECKING, Any, Final

from protocols.records import (
    FieldSpec,
    Kind,
    choice,
    fields_of,
    flag,
    integer,
    octets,
    quantity,
    value_check,
)
from protocols.truth import DriveTruth

if TYPE_CHECKING:
    import can

__all__ = [
    "CYCLE_TOPIC",
    "FRAMES_TOPIC",
    "JSON_SCHEMA_DIALECT",
    "MESSAGE_ENCODING",
    "PATTERNS",
    "PDO_TOPIC",
    "SCHEMA_ENCODING",
    "TOPICS",
    "TRUTH_TOPIC",
    "CanFrame",
    "ControllerCycle",
    "Direction",
    "DriveTruth",
    "FieldSpec",
    "Kind",
    "PdoSignals",
    "Record",
    "TopicSpec",
    "encode_record",
    "frame_from_message",
    "to_json",
]

FRAMES_TOPIC: Final = "/can/frames"
CYCLE_TOPIC: Final = "/controller/cycle"
TRUTH_TOPIC: Final = "/drive/truth"
PDO_TOPIC: Final = "/can/pdo"

SCHEMA_ENCODING: Final = "jsonschema"
MESSAGE_ENCODING: Final = "json"
JSON_SCHEMA_DIALECT: Final = "https://json-schema.org/draft/2020-12/schema"

JsonScalar = int | float | bool | str | None

_MAX_CAN_ID: Final = 0x1FFF_FFFF
_MAX_DLC: Final = 15


class Direction(StrEnum):
    """Which way a frame went, seen from the tap that recorded it."""

    TX = "tx"
    RX = "rx"


_DIRECTIONS: Final = tuple(d.value for d in Direction)

#: The zero-velocity patterns of 000 a cycle can record (the names of
#: :class:`hil.reference.patterns.VelocityPattern`), and "" outside a zero-velocity region.
PATTERNS: Final = ("", "P2N", "N2P", "P2P", "N2N")


@dataclass(frozen=True, kw_only=True, slots=True)
class CanFrame:
    """One CAN 2.0 frame seen on the bus; log time = the frame's timestamp, ns. ``dlc`` 9..15
    mean 8 bytes."""

    cycle: int | None = integer(
        "controller cycle the frame belongs to; null for frames outside the cycle",
        minimum=0, optional=True, default=None,
    )  # fmt: skip
    id: int = integer("arbitration identifier", minimum=0, maximum=_MAX_CAN_ID)
    extended: bool = flag("29-bit identifier (CAN 2.0 B)", default=False)
    remote: bool = flag("remote transmission request", default=False)
    dlc: int = integer("data length code", minimum=0, maximum=_MAX_DLC)
    data: bytes = octets("data bytes, lower-case hex", default=b"")
    direction: Direction = choice("tx: sent by the tap's side; rx: received", _DIRECTIONS)


@dataclass(frozen=True, kw_only=True, slots=True)
class ControllerCycle:
    """One controller cycle, SI; ``fresh`` is False when this cycle's feedback did not arrive
    (the values are the last ones known); ``slack`` is NaN in lockstep (no deadline);
    ``pattern`` is the label of :class:`hil.reference.patterns.PatternClassifier` (a
    :class:`~hil.reference.patterns.VelocityPattern` name, "" for none)."""

    cycle: int = integer("controller cycle index", minimum=0)
    t: float = quantity("s", "controller time since the start of the trial")
    ref_position: float = quantity("m", "reference position")
    ref_velocity: float = quantity("m/s", "reference velocity")
    ref_acceleration: float = quantity("m/s^2", "reference acceleration")
    pattern: str = choice(
        "000's velocity pattern of the reference in a zero-velocity region (P2N, N2P, P2P, "
        "N2N: from the sign of the velocity before to that of the acceleration); empty outside",
        PATTERNS, default="",
    )  # fmt: skip
    position: float = quantity("m", "measured position")
    velocity: float = quantity("m/s", "measured velocity")
    error: float = quantity("m", "position error, reference minus measured")
    velocity_error: float = quantity("m/s", "velocity error, reference minus measured")
    u_inertia: float = quantity("N", "inertia feedforward force (with PTC: its feedforward)")
    u_friction: float = quantity("N", "friction compensation force")
    u_feedback: float = quantity("N", "feedback force")
    u_extra: float = quantity("N", "any further force term")
    u_total: float = quantity("N", "total commanded force")
    u_sent: float = quantity("N", "force commanded to the drive: u_total within the link's limit")
    fresh: bool = flag("feedback arrived this cycle")
    slack: float = quantity(
        "s", "time left to the cycle's deadline, negative when missed; null in lockstep",
        default=math.nan,
    )  # fmt: skip
    node_id: int | None = integer(
        "CANopen node id of the drive this cycle's axis commands (a trial with several axes "
        "records one cycle per axis); null in recordings made before it: the trial's node id",
        minimum=1, maximum=127, optional=True, default=None,
    )  # fmt: skip


_WORD: Final = 0xFFFF


@dataclass(frozen=True, kw_only=True, slots=True)
class PdoSignals:
    """The cyclic PDOs of one drive in one SYNC period, decoded: each signal as its latest
    frame gave it (null / NaN before any frame carried it); the ``*_raw`` values in drive units
    as sent (exact integers), the others SI at the nut where the drive's scaling is known
    (0x608F, 0x6076, 0x6092; NaN where it is not). Log time: the last PDO frame of the period,
    ns."""

    cycle: int | None = integer(
        "controller cycle of the frames; null for frames outside the cycle or in a CAN log",
        minimum=0, optional=True, default=None,
    )  # fmt: skip
    node_id: int = integer("CANopen node id of the drive", minimum=1, maximum=127)
    statusword: int | None = integer(
        "statusword 0x6041", minimum=0, maximum=_WORD, optional=True, default=None
    )
    controlword: int | None = integer(
        "controlword 0x6040", minimum=0, maximum=_WORD, optional=True, default=None
    )
    error_code: int | None = integer(
        "error code 0x603F", minimum=0, maximum=_WORD, optional=True, default=None
    )
    position_raw: float = quantity(
        "counts", "position actual value 0x6064 as sent", default=math.nan
    )
    velocity_raw: float = quantity(
        "counts/s", "velocity actual value 0x606C as sent", default=math.nan
    )
    torque_raw: float = quantity(
        "per mille", "torque actual value 0x6077 as sent (of the rated torque)", default=math.nan
    )
    target_torque_raw: float = quantity(
        "per mille", "target torque 0x6071 as sent (of the rated torque)", default=math.nan
    )
    position: float = quantity("m", "position actual value at the nut", default=math.nan)
    velocity: float = quantity("m/s", "velocity actual value at the nut", default=math.nan)
    force: float = quantity("N", "torque actual value as the force at the nut", default=math.nan)
    target_force: float = quantity("N", "target torque as the force at the nut", default=math.nan)


Record = CanFrame | ControllerCycle | DriveTruth | PdoSignals


# -- JSON, derived from the declarations ---------------------------------------------------


def _finite(value: object) -> float | None:
    x = float(value)  # type: ignore[arg-type]
    return x if math.isfinite(x) else None


def _hex(value: object) -> str:
    return bytes(value).hex()  # type: ignore[call-overload, no-any-return]


def _json_value(spec: FieldSpec) -> Callable[[Any], JsonScalar]:
    """What a field's value becomes in the JSON object (integers and choices checked as the
    declaration says, :func:`protocols.records.value_check`)."""
    if spec.kind in (Kind.INT, Kind.OPTIONAL_INT, Kind.CHOICE):
        checked: Callable[[Any], JsonScalar] = value_check(spec)
        return checked
    converters: dict[Kind, Callable[[Any], JsonScalar]] = {
        Kind.FLOAT: _finite,
        Kind.BOOL: bool,
        Kind.HEX: _hex,
    }
    return converters[spec.kind]


def _number_text(value: object) -> str:
    x = float(value)  # type: ignore[arg-type]
    return repr(x) if _isfinite(x) else "null"


def _field_text(spec: FieldSpec, scope: dict[str, object]) -> str:
    """The f-string replacement field writing ``spec``'s value of the record ``r`` into the
    JSON text, as ``json`` writes it (floats by repr, non-finite ones as null); an integer out
    of its bounds or a string not among its choices goes to the field's check, which raises."""
    v = f"r.{spec.name}"
    if spec.kind is Kind.FLOAT:
        return f"{{_number({v})}}"
    if spec.kind is Kind.BOOL:
        return f'{{"true" if {v} else "false"}}'
    if spec.kind is Kind.HEX:
        return f'"{{_hex({v})}}"'
    check = f"_check_{spec.name}"
    scope[check] = value_check(spec)
    if spec.kind is Kind.CHOICE:
        return f'"{{{check}({v})}}"'
    bounds = [f"{spec.minimum} <= {v}"] if spec.minimum is not None else []
    bounds += [f"{v} <= {spec.maximum}"] if spec.maximum is not None else []
    number = (
        f"(_index({v}) if {' and '.join(bounds)} else {check}({v}))" if bounds else (f"_index({v})")
    )
    if spec.kind is Kind.OPTIONAL_INT:
        return f'{{"null" if {v} is None else {number}}}'
    return f"{{{number}}}"


def _text_encoder(record_type: type) -> Callable[[Any], bytes]:
    """A function writing a record's compact JSON text directly: one f-string of the fields'
    texts (:func:`_field_text`), built from the declarations once, so that it costs what a
    hand-written one does (every record of every cycle is encoded)."""
    scope: dict[str, object] = {"_index": operator.index, "_number": _number_text, "_hex": _hex}
    body = ",".join(f'"{s.name}":{_field_text(s, scope)}' for s in fields_of(record_type))
    source = f"def encode(r):\n    return f'{{{{{body}}}}}'.encode()\n"
    exec(compile(source, f"<JSON text of {record_type.__name__}>", "exec"), scope)
    encode = scope["encode"]
    assert callable(encode)
    return encode


class _JsonCodec:
    """The JSON object and the compact JSON text of one record type, derived from its fields."""

    def __init__(self, record_type: type) -> None:
        specs = fields_of(record_type)
        self._names = [s.name for s in specs]
        self._getters = [operator.attrgetter(s.name) for s in specs]
        self._objects = [_json_value(s) for s in specs]
        self.text = _text_encoder(record_type)

    def obj(self, record: object) -> dict[str, JsonScalar]:
        return {
            n: f(g(record))
            for n, g, f in zip(self._names, self._getters, self._objects, strict=True)
        }


_CODECS: Final = {t: _JsonCodec(t) for t in (CanFrame, ControllerCycle, DriveTruth, PdoSignals)}


def to_json(record: Record) -> dict[str, JsonScalar]:
    """The JSON object of ``record`` (``data`` as lower-case hex, non-finite floats as None).

    :raises TypeError, ValueError: as :func:`encode_record`."""
    codec = _CODECS.get(type(record))
    if codec is None:
        raise TypeError(f"{type(record).__name__} is the record of no topic")
    return codec.obj(record)


def encode_record(record: Record) -> bytes:
    """Serialise ``record`` as compact UTF-8 JSON (what goes into the MCAP message): the text
    ``json`` writes for :func:`to_json`.

    :raises TypeError, ValueError: if a field has a value of the wrong type or out of its
        declared bounds, or ``record`` is of no topic.
    """
    codec = _CODECS.get(type(record))
    if codec is None:
        raise TypeError(f"{type(record).__name__} is the record of no topic")
    return codec.text(record)


def frame_from_message(
    msg: can.Message, direction: Direction, cycle: int | None = None
) -> tuple[int, CanFrame]:
    """The log time [ns] and record of a python-can message.

    :param msg: a CAN 2.0 data or remote frame; its ``timestamp`` [s] becomes the log time.
    :param direction: ``tx`` or ``rx`` as seen by the tap.
    :param cycle: controller cycle the frame belongs to, if known.
    :raises ValueError: for error frames and CAN FD frames (not part of the schema).
    """
    if msg.is_error_frame or msg.is_fd:
        raise ValueError("error frames and CAN FD frames are not recorded on /can/frames")
    record = CanFrame(
        cycle=cycle,
        id=msg.arbitration_id,
        extended=msg.is_extended_id,
        remote=msg.is_remote_frame,
        dlc=msg.dlc,
        data=bytes(msg.data),
        direction=direction,
    )
    return round(msg.timestamp * 1e9), record


# -- JSON schemas ---------------------------------------------------------------------------


def property_schema(spec: FieldSpec) -> dict[str, object]:
    """The JSON-schema property of a field (one type name; see the module docstring)."""
    types: dict[Kind, dict[str, object]] = {
        Kind.INT: {"type": "integer"},
        Kind.OPTIONAL_INT: {"type": "integer"},
        Kind.FLOAT: {"type": "number"},
        Kind.BOOL: {"type": "boolean"},
        Kind.HEX: {"type": "string", "pattern": "^([0-9a-f]{2})*$"},
        Kind.CHOICE: {"type": "string", "enum": list(spec.choices)},
    }
    prop = types[spec.kind]
    if spec.minimum is not None:
        prop["minimum"] = spec.minimum
    if spec.maximum is not None:
        prop["maximum"] = spec.maximum
    prop["description"] = spec.description
    return prop


@dataclass(frozen=True)
class TopicSpec:
    """A topic: its name, schema name, record class and what one message is; its fields are
    the record class's declarations.

    :param topic: MCAP channel topic.
    :param schema_name: MCAP schema name (the JSON schema's title).
    :param record_type: the dataclass of its records.
    :param description: what one message is.
    :param added: fields that recordings made before them lack; the reader gives them null
        (a choice field: "", which must be one of its choices).
    """

    topic: str
    schema_name: str
    record_type: type[Record]
    description: str
    added: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        by_name = {f.name: f for f in self.fields}
        for name in self.added:
            spec = by_name.get(name)
            if spec is None or (spec.kind is Kind.CHOICE and "" not in spec.choices):
                raise ValueError(f"{self.topic}: added field {name!r} is no field with a null")

    @property
    def fields(self) -> tuple[FieldSpec, ...]:
        """The fields, in JSON order."""
        return fields_of(self.record_type)

    def json_schema(self) -> dict[str, object]:
        """The JSON schema of one message."""
        return {
            "$schema": JSON_SCHEMA_DIALECT,
            "title": self.schema_name,
            "description": self.description,
            "type": "object",
            "properties": {f.name: property_schema(f) for f in self.fields},
            "required": [f.name for f in self.fields],
        }

    def schema_data(self) -> bytes:
        """The JSON schema as the bytes stored in the MCAP schema record."""
        return json.dumps(self.json_schema(), indent=1).encode()


#: The topics of a recording, by topic name.
TOPICS: Final[Mapping[str, TopicSpec]] = {
    spec.topic: spec
    for spec in (
        TopicSpec(
            FRAMES_TOPIC,
            "hil.CanFrame",
            CanFrame,
            "One CAN frame seen on the bus; log time is the frame's timestamp in ns.",
        ),
        TopicSpec(
            CYCLE_TOPIC,
            "hil.ControllerCycle",
            ControllerCycle,
            "One controller cycle: reference, feedback, force terms and the force sent (SI).",
            added=("u_sent", "pattern", "node_id"),  # before u_sent: torque [N m], now at the nut
        ),
        TopicSpec(
            TRUTH_TOPIC,
            "hil.DriveTruth",
            DriveTruth,
            "One drive cycle of the emulated plant: ground-truth states and forces (SI).",
        ),
        TopicSpec(
            PDO_TOPIC,
            "hil.PdoSignals",
            PdoSignals,
            "The cyclic PDOs of one drive in one SYNC period, decoded (SI at the nut).",
        ),
    )
}
