"""The record dataclasses, their JSON and their JSON schemas agree, and Foxglove can parse the
schemas (one type name per field, no ``null`` type)."""

from __future__ import annotations

import dataclasses
import json
import math

import can
import pytest

from hil.recording.schemas import (
    CYCLE_TOPIC,
    FRAMES_TOPIC,
    MESSAGE_ENCODING,
    PATTERNS,
    SCHEMA_ENCODING,
    TOPICS,
    TRUTH_TOPIC,
    CanFrame,
    ControllerCycle,
    Direction,
    DriveTruth,
    encode_record,
    frame_from_message,
    to_json,
)

_FOXGLOVE_TYPES = {"boolean", "string", "number", "integer", "object", "array"}


def _cycle(**changes: object) -> ControllerCycle:
    values: dict[str, object] = {
        name: float(i) for i, name in enumerate(f.name for f in TOPICS[CYCLE_TOPIC].fields)
    }
    values.update(cycle=3, fresh=True, pattern="P2P", node_id=1)
    values.update(changes)
    return ControllerCycle(**values)  # type: ignore[arg-type]


def _truth() -> DriveTruth:
    values: dict[str, object] = {
        name: float(i) for i, name in enumerate(f.name for f in TOPICS[TRUTH_TOPIC].fields)
    }
    values.update(cycle=4, node_id=2)
    return DriveTruth(**values)  # type: ignore[arg-type]


def _frame() -> CanFrame:
    return CanFrame(cycle=None, id=0x181, dlc=2, data=b"\x01\xab", direction=Direction.RX)


def test_the_exact_field_names_per_topic() -> None:
    assert [f.name for f in TOPICS[FRAMES_TOPIC].fields] == [
        "cycle", "id", "extended", "remote", "dlc", "data", "direction",
    ]  # fmt: skip
    assert [f.name for f in TOPICS[CYCLE_TOPIC].fields] == [
        "cycle", "t", "ref_position", "ref_velocity", "ref_acceleration", "pattern",
        "position", "velocity", "error", "velocity_error", "u_inertia", "u_friction",
        "u_feedback", "u_extra", "u_total", "u_sent", "fresh", "slack", "node_id",
    ]  # fmt: skip
    assert TOPICS[CYCLE_TOPIC].added == ("u_sent", "pattern", "node_id")
    assert [f.name for f in TOPICS[TRUTH_TOPIC].fields] == [
        "cycle", "t", "motor_position", "motor_velocity", "load_position", "load_velocity",
        "friction_force", "applied_force", "commanded_torque", "node_id",
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("topic", "record"),
    [(FRAMES_TOPIC, _frame()), (CYCLE_TOPIC, _cycle()), (TRUTH_TOPIC, _truth())],
)
def test_dataclass_json_and_schema_list_the_same_fields(topic: str, record: object) -> None:
    spec = TOPICS[topic]
    names = [f.name for f in spec.fields]
    assert spec.record_type is type(record)
    assert [f.name for f in dataclasses.fields(spec.record_type)] == names
    assert list(to_json(record)) == names  # type: ignore[arg-type]
    schema = spec.json_schema()
    assert list(schema["properties"]) == names  # type: ignore[call-overload]
    assert schema["required"] == names


def test_each_kind_of_field_has_the_json_schema_foxglove_reads() -> None:
    """The properties the declarations give, as the recordings have always carried them."""
    frames = TOPICS[FRAMES_TOPIC].json_schema()["properties"]
    assert frames == {  # type: ignore[comparison-overlap]
        "cycle": {"type": "integer", "minimum": 0, "description":
                  "controller cycle the frame belongs to; null for frames outside the cycle"},
        "id": {"type": "integer", "minimum": 0, "maximum": 0x1FFFFFFF,
               "description": "arbitration identifier"},
        "extended": {"type": "boolean", "description": "29-bit identifier (CAN 2.0 B)"},
        "remote": {"type": "boolean", "description": "remote transmission request"},
        "dlc": {"type": "integer", "minimum": 0, "maximum": 15, "description": "data length code"},
        "data": {"type": "string", "pattern": "^([0-9a-f]{2})*$",
                 "description": "data bytes, lower-case hex"},
        "direction": {"type": "string", "enum": ["tx", "rx"],
                      "description": "tx: sent by the tap's side; rx: received"},
    }  # fmt: skip
    truth = TOPICS[TRUTH_TOPIC].json_schema()["properties"]
    assert truth["friction_force"] == {  # type: ignore[index]
        "type": "number",
        "description": "friction force of the plant (ground truth) [N]; null when not finite",
    }
    assert truth["node_id"] == {  # type: ignore[index]
        "type": "integer", "minimum": 1, "maximum": 127,
        "description": "CANopen node id of the drive",
    }  # fmt: skip


def test_the_pattern_is_a_choice_of_the_classifier_names_or_empty() -> None:
    from hil.reference.patterns import VelocityPattern

    assert ("", *(p.name for p in VelocityPattern)) == PATTERNS
    cycles = TOPICS[CYCLE_TOPIC].json_schema()["properties"]
    assert cycles["pattern"]["type"] == "string"  # type: ignore[index]
    assert cycles["pattern"]["enum"] == ["", "P2N", "N2P", "P2P", "N2N"]  # type: ignore[index]
    assert ControllerCycle(**{**dataclasses.asdict(_cycle()), "pattern": ""}).pattern == ""
    del_pattern = {k: v for k, v in dataclasses.asdict(_cycle()).items() if k != "pattern"}
    assert ControllerCycle(**del_pattern).pattern == ""  # the default: no region
    assert to_json(_cycle(pattern="N2N"))["pattern"] == "N2N"
    assert b'"pattern":"N2N"' in encode_record(_cycle(pattern="N2N"))
    with pytest.raises(ValueError, match="pattern: one of"):
        encode_record(_cycle(pattern="P2X"))


def test_an_added_field_must_exist_and_a_choice_must_allow_empty() -> None:
    from hil.recording.schemas import TopicSpec

    with pytest.raises(ValueError, match="'nosuch'"):
        TopicSpec("/x", "hil.X", ControllerCycle, "x", added=("nosuch",))
    with pytest.raises(ValueError, match="'direction'"):
        TopicSpec("/y", "hil.Y", CanFrame, "y", added=("direction",))


def test_schemas_are_json_schema_that_foxglove_parses() -> None:
    assert (SCHEMA_ENCODING, MESSAGE_ENCODING) == ("jsonschema", "json")
    for spec in TOPICS.values():
        schema = json.loads(spec.schema_data())
        assert schema["type"] == "object"
        assert schema["title"] == spec.schema_name
        for name, prop in schema["properties"].items():
            assert isinstance(prop["type"], str), name  # Foxglove rejects type lists
            assert prop["type"] in _FOXGLOVE_TYPES, name
            assert prop["description"], name
    cycle_schema = json.loads(TOPICS[CYCLE_TOPIC].schema_data())
    units = [prop["description"] for prop in cycle_schema["properties"].values()]
    assert any("[N]" in d for d in units) and any("[m/s^2]" in d for d in units)


def test_non_finite_floats_become_null() -> None:
    obj = to_json(_cycle(error=math.nan, u_total=math.inf, slack=-math.inf))
    assert obj["error"] is None and obj["u_total"] is None and obj["slack"] is None
    assert obj["t"] == 1.0
    text = encode_record(_cycle(error=math.nan)).decode()
    assert '"error":null' in text and "NaN" not in text


def test_frame_json_has_hex_data_and_null_cycle() -> None:
    assert to_json(_frame()) == {
        "cycle": None,
        "id": 0x181,
        "extended": False,
        "remote": False,
        "dlc": 2,
        "data": "01ab",
        "direction": "rx",
    }


def test_wrongly_typed_field_does_not_encode() -> None:
    with pytest.raises(TypeError):
        encode_record(_cycle(cycle=1.5))
    with pytest.raises(ValueError):
        encode_record(_cycle(t="soon"))


def test_frame_from_a_python_can_message() -> None:
    msg = can.Message(
        timestamp=12.5, arbitration_id=0x1ABCDEF, is_extended_id=True, data=b"\x05\x06"
    )
    log_time, frame = frame_from_message(msg, Direction.TX, cycle=7)
    assert log_time == 12_500_000_000
    assert frame == CanFrame(
        cycle=7, id=0x1ABCDEF, extended=True, dlc=2, data=b"\x05\x06", direction=Direction.TX
    )
    with pytest.raises(ValueError):
        frame_from_message(can.Message(is_error_frame=True), Direction.RX)


def test_fast_encoders_write_exactly_what_json_writes() -> None:
    """encode_record's direct JSON text equals json's for to_json, NaN and inf included."""
    import json
    import random

    from hil.recording.schemas import CanFrame, ControllerCycle, Direction, DriveTruth

    rng = random.Random(5)
    specials = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-300, 1e300]

    def value() -> float:
        return rng.choice(specials) if rng.random() < 0.2 else rng.uniform(-1e3, 1e3)

    for _ in range(200):
        records = [
            ControllerCycle(
                cycle=rng.randrange(10**6), t=value(), ref_position=value(), ref_velocity=value(),
                ref_acceleration=value(), position=value(), velocity=value(), error=value(),
                velocity_error=value(), u_inertia=value(), u_friction=value(),
                u_feedback=value(), u_extra=value(), u_total=value(), u_sent=value(),
                fresh=rng.random() < 0.5, slack=value(), pattern=rng.choice(PATTERNS),
            ),
            DriveTruth(
                cycle=rng.randrange(10**6), t=value(), motor_position=value(),
                motor_velocity=value(), load_position=value(), load_velocity=value(),
                friction_force=value(), applied_force=value(), commanded_torque=value(),
                node_id=rng.randrange(1, 128),
            ),
            CanFrame(
                cycle=rng.choice([None, rng.randrange(10**6)]), id=rng.randrange(0x800),
                extended=rng.random() < 0.5, remote=rng.random() < 0.5, dlc=rng.randrange(9),
                data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
                direction=rng.choice([Direction.TX, Direction.RX]),
            ),
        ]  # fmt: skip
        for record in records:
            expected = json.dumps(to_json(record), separators=(",", ":"), allow_nan=False)
            assert encode_record(record) == expected.encode()
