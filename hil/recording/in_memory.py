"""A recording held in memory: what the direct engine analyses without writing a file.

:func:`recording_of` turns records into the same :class:`~hil.recording.reader.Recording` that
:func:`~hil.recording.reader.read_recording` gives for a file holding them: each record's field
values go through the reader's own column rules (a float is the same float whether it went
through JSON or not; NaN stays NaN where JSON's null becomes NaN), so a metric of the one
equals the metric of the other (tested).
"""

from __future__ import annotations

import operator
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from hil.recording.log_topic import LogEntry
from hil.recording.reader import Recording, TopicBuilder
from hil.recording.schemas import CYCLE_TOPIC, FRAMES_TOPIC, PDO_TOPIC, TOPICS, TRUTH_TOPIC, Record

__all__ = ["recording_of"]


def recording_of(
    path: Path,
    metadata: Mapping[str, Mapping[str, str]],
    topics: Mapping[str, Iterable[tuple[int, Record]]],
    log: Sequence[LogEntry] = (),
) -> Recording:
    """A complete recording of ``topics`` (topic -> (log time [ns], record) in order; a topic
    left out is empty) and the events ``log``, with ``path`` as its name and ``metadata`` as
    its records."""
    unknown = set(topics) - set(TOPICS)
    if unknown:
        raise ValueError(f"no such topic: {', '.join(sorted(unknown))}")
    builders = {topic: TopicBuilder(path, spec) for topic, spec in TOPICS.items()}
    for topic, records in topics.items():
        builder = builders[topic]
        values = operator.attrgetter(*(f.name for f in builder.spec.fields))
        for log_time, record in records:
            builder.add_row(log_time, values(record))
    tables = {topic: builder.table() for topic, builder in builders.items()}
    return Recording(
        path=path,
        frames=tables[FRAMES_TOPIC],
        cycles=tables[CYCLE_TOPIC],
        truth=tables[TRUTH_TOPIC],
        metadata={name: dict(record) for name, record in metadata.items()},
        attachments=(),
        truncated=False,
        problem="",
        pdo=tables[PDO_TOPIC],
        log=tuple(log),
    )
