"""The recording's topics served live over the Foxglove WebSocket protocol (``hil run --live``).

:class:`LiveServer` starts a Foxglove SDK server (the optional extra ``live``:
``pip install 'friction-hil-bench[live]'``) with one channel per topic of the recording, with
the same JSON schemas, and is the recorder's ``live`` sink: every message the recorder writes
is published as written (from the recording's side, never from the control loop's own code;
with nobody connected the SDK drops a message at once). Foxglove connects with "Open
connection" to ``ws://HOST:PORT``.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from hil.recording.log_topic import LOG_SCHEMA_NAME, LOG_TOPIC, log_json_schema
from hil.recording.schemas import MESSAGE_ENCODING, SCHEMA_ENCODING, TOPICS
from kernel.errors import BenchError

__all__ = ["DEFAULT_PORT", "FOXGLOVE_LAYOUT", "LiveServer", "LiveViewError"]

DEFAULT_PORT = 8765
"""Foxglove's default WebSocket port."""
FOXGLOVE_LAYOUT = Path(__file__).with_name("foxglove-layout.json")
"""The shipped Foxglove layout (Layouts > Import): error, velocity and force terms against the
trial's time ``t``, the plant's truth, the PDO feedback, the log and the raw frames."""


class LiveViewError(BenchError, RuntimeError):
    """The live view cannot start: the SDK is missing or the port is taken."""


def _schemas() -> dict[str, tuple[str, bytes]]:
    """Topic -> (schema name, JSON schema bytes), as the recording holds them."""
    schemas = {t: (s.schema_name, s.schema_data()) for t, s in TOPICS.items()}
    schemas[LOG_TOPIC] = (LOG_SCHEMA_NAME, json.dumps(log_json_schema()).encode())
    return schemas


class LiveServer:
    """A Foxglove WebSocket server for the topics of a recording.

    :param port: TCP port (0: any free one; :attr:`port` tells which).
    :param host: address to listen on.
    :raises LiveViewError: without the Foxglove SDK, or when the server cannot start.
    """

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1") -> None:
        try:
            import foxglove
        except ImportError as err:
            raise LiveViewError(
                "--live needs the Foxglove SDK, which is not installed: "
                "pip install 'friction-hil-bench[live]'"
            ) from err
        self.host = host
        self._context: Any = foxglove.Context()
        self._channels: dict[str, Any] = {
            topic: foxglove.Channel(
                topic,
                schema=foxglove.Schema(name=name, encoding=SCHEMA_ENCODING, data=data),
                message_encoding=MESSAGE_ENCODING,
                context=self._context,
            )
            for topic, (name, data) in _schemas().items()
        }
        try:
            self._server: Any = foxglove.start_server(
                name="friction-hil-bench", host=host, port=port, context=self._context
            )
        except Exception as err:  # the SDK raises its own error for a port in use
            raise LiveViewError(f"--live-port {port}: the live view cannot start ({err})") from err

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    @property
    def url(self) -> str:
        """Where Foxglove connects."""
        return f"ws://{self.host}:{self.port}"

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics served."""
        return tuple(self._channels)

    def __call__(self, topic: str, log_time: int, data: bytes) -> None:
        """Publish one message (the recorder's ``live`` sink)."""
        self._channels[topic].log(data, log_time=log_time)

    def close(self) -> None:
        """Stop the server."""
        self._server.stop()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
