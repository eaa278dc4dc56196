"""The recording's log topic ``/log``: a trial's story on the timeline, as Foxglove's Log schema.

One message per event: the trial's start and end (and how it ended), faults, EMCY frames
(decoded with :mod:`protocols.error_codes`), CiA 402 power-state changes seen in the
statusword, warnings issued while the trial ran. Messages are ``foxglove.Log`` JSON objects
(``timestamp`` {``sec``, ``nsec``}, ``level`` 1-5, ``message``, ``name``, ``file``, ``line``), so
Foxglove's Log panel lists them and its timeline marks them. The log time of each message is its
timestamp in ns.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Final

from protocols import codec
from protocols.cia402 import PowerState
from protocols.error_codes import EmcyCode, ErrorRegister, ManufacturerCode
from protocols.errors import DecodeError

__all__ = [
    "LOG_SCHEMA_NAME",
    "LOG_TOPIC",
    "LogEntry",
    "LogLevel",
    "emcy_entry",
    "encode_log",
    "log_from_json",
    "log_json_schema",
    "state_change_entry",
]

LOG_TOPIC: Final = "/log"
LOG_SCHEMA_NAME: Final = "foxglove.Log"
_NS: Final = 1_000_000_000


class LogLevel(IntEnum):
    """Foxglove's log levels (``foxglove.LogLevel``)."""

    DEBUG = 1
    INFO = 2
    WARNING = 3
    ERROR = 4
    FATAL = 5


@dataclass(frozen=True, slots=True)
class LogEntry:
    """One event of a trial.

    :param time_ns: when it happened, ns since the Unix epoch (the message's log time).
    :param level: how serious it is.
    :param message: what happened, one line.
    :param name: who reports it: ``"trial"``, ``"node 1"``, ``"warnings"``.
    :param file: the source file of a warning, else empty.
    :param line: its line, else 0.
    """

    time_ns: int
    level: LogLevel
    message: str
    name: str = "trial"
    file: str = ""
    line: int = 0


def log_json_schema() -> dict[str, object]:
    """The JSON schema of ``foxglove.Log`` (the fields Foxglove's Log panel reads)."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": LOG_SCHEMA_NAME,
        "description": "A log message",
        "type": "object",
        "properties": {
            "timestamp": {
                "type": "object",
                "title": "time",
                "properties": {
                    "sec": {"type": "integer", "minimum": 0},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": _NS - 1},
                },
                "description": "Timestamp of the log message",
            },
            "level": {
                "title": "foxglove.LogLevel",
                "description": "Log level: 1 debug, 2 info, 3 warning, 4 error, 5 fatal",
                "oneOf": [{"title": level.name, "const": level.value} for level in LogLevel],
            },
            "message": {"type": "string", "description": "Log message"},
            "name": {"type": "string", "description": "Process or node name"},
            "file": {"type": "string", "description": "Filename"},
            "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
        },
    }


def _json(entry: LogEntry) -> dict[str, Any]:
    sec, nsec = divmod(entry.time_ns, _NS)
    return {
        "timestamp": {"sec": sec, "nsec": nsec},
        "level": int(entry.level),
        "message": entry.message,
        "name": entry.name,
        "file": entry.file,
        "line": entry.line,
    }


def encode_log(entry: LogEntry) -> bytes:
    """The compact UTF-8 JSON of ``entry`` (what goes into the MCAP message)."""
    return json.dumps(_json(entry), separators=(",", ":"), ensure_ascii=False).encode()


def log_from_json(obj: dict[str, Any]) -> LogEntry:
    """An entry from its JSON object.

    :raises KeyError, TypeError, ValueError: for an object that is not a ``foxglove.Log``."""
    stamp = obj["timestamp"]
    return LogEntry(
        time_ns=int(stamp["sec"]) * _NS + int(stamp["nsec"]),
        level=LogLevel(int(obj["level"])),
        message=str(obj["message"]),
        name=str(obj.get("name", "")),
        file=str(obj.get("file", "")),
        line=int(obj.get("line", 0)),
    )


def _name(enum: type[IntEnum], value: int) -> str:
    try:
        return enum(value).name
    except ValueError:
        return "unknown"


def emcy_entry(time_ns: int, node_id: int, data: bytes) -> LogEntry | None:
    """The entry of an EMCY frame's data (CiA 301: error code, error register, manufacturer
    bytes; this drive's byte 3 names the condition); None for data that is no EMCY. An error
    reset (code 0) is INFO, any other code ERROR."""
    try:
        emcy = codec.decode_emcy(data)
    except DecodeError:
        return None
    code = emcy.error_code
    register = ", ".join(b.name or "" for b in ErrorRegister if emcy.error_register & b)
    condition = _name(ManufacturerCode, emcy.manufacturer[0]) if emcy.manufacturer else ""
    message = (
        f"EMCY 0x{code:04X} {_name(EmcyCode, code)}, error register 0x{emcy.error_register:02X}"
        f"{f' ({register})' if register else ''}"
        f"{f', condition {condition}' if condition not in ('', 'NONE') else ''}"
        f", manufacturer bytes {emcy.manufacturer.hex()}"
    )
    level = LogLevel.INFO if code == EmcyCode.NO_ERROR else LogLevel.ERROR
    return LogEntry(time_ns, level, message, f"node {node_id}")


def power_state(statusword: int) -> PowerState | None:
    """The CiA 402 power state coded in ``statusword``, None if it codes none."""
    try:
        return PowerState.from_statusword(statusword)
    except DecodeError:
        return None


def state_change_entry(
    time_ns: int, node_id: int, before: PowerState | None, statusword: int
) -> LogEntry | None:
    """The entry of a power-state change to the one ``statusword`` codes (None when the state
    is ``before``, or the statusword codes none): ERROR into FAULT or its reaction, else INFO."""
    state = power_state(statusword)
    if state is None or state == before:
        return None
    was = before.name if before is not None else "unknown"
    faulted = state in (PowerState.FAULT, PowerState.FAULT_REACTION_ACTIVE)
    return LogEntry(
        time_ns,
        LogLevel.ERROR if faulted else LogLevel.INFO,
        f"CiA 402 state {was} -> {state.name} (statusword 0x{statusword:04X})",
        f"node {node_id}",
    )
