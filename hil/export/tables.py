"""Every topic of a recording as one CSV or Parquet file, for pandas users.

``--format csv`` and ``--format parquet`` write a directory with one file per topic, named
after the topic's last part: ``cycle``, ``truth``, ``pdo`` and ``frames`` (``.csv`` or
``.parquet``). Columns: ``log_time_ns``, then every field of the topic with its SI unit in the
name (:mod:`hil.export.columns`). In CSV, null is an empty cell, a NaN is ``nan`` and the bytes
of a frame are lower-case hex; the CSV of the frames is python-can's own (:class:`can.CSVWriter`:
``timestamp``, ``arbitration_id``, ``extended``, ``remote``, ``error``, ``dlc``, ``data`` in
base64), so that :class:`can.LogReader` reads it too; the Parquet of the frames has every field
of ``/can/frames`` (direction and cycle as well).
"""

from __future__ import annotations

from pathlib import Path
from typing import Final, Literal

import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from hil.export.can_log import write_can_log
from hil.export.columns import arrow_table, table_name
from hil.recording.reader import Recording
from hil.recording.schemas import FRAMES_TOPIC, TOPICS

__all__ = ["TABLE_FORMATS", "TableFormat", "table_files", "write_table"]

TableFormat = Literal["csv", "parquet"]
TABLE_FORMATS: Final = ("csv", "parquet")


def table_files(folder: Path, fmt: TableFormat) -> dict[str, Path]:
    """Topic -> the file its table goes to."""
    return {topic: folder / f"{table_name(topic)}.{fmt}" for topic in TOPICS}


def write_table(recording: Recording, topic: str, path: Path, fmt: TableFormat) -> None:
    """One topic's table to ``path``."""
    table = recording.table(topic)
    if fmt == "csv" and topic == FRAMES_TOPIC:
        write_can_log(table, path, "csv")
    elif fmt == "csv":
        pa_csv.write_csv(arrow_table(table, hex_data=True), path)
    else:
        pq.write_table(arrow_table(table), path)
