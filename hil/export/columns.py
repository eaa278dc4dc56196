"""A topic's fields as named columns, SI units in the names (``position_m``, ``u_total_N``,
``velocity_m_per_s``, ``t_s``), derived from the declarations of
:mod:`hil.recording.schemas` and :mod:`protocols.records`: a field that is a quantity gets its
unit appended, any other keeps its name; the message's log time is ``log_time_ns``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from hil.recording.reader import LOG_TIME, NO_CYCLE, Table
from hil.recording.schemas import TOPICS, FieldSpec, Kind

__all__ = ["arrow_table", "column_name", "table_name", "unit_suffix"]


def unit_suffix(unit: str) -> str:
    """A unit as it goes into a column name: ``m/s^2`` -> ``m_per_s2``, ``N m`` -> ``N_m``,
    ``per mille`` -> ``per_mille``."""
    return unit.replace("/", "_per_").replace("^", "").replace(" ", "_")


def column_name(spec: FieldSpec) -> str:
    """The column of a field: its name, with ``_`` and its unit for a quantity."""
    if spec.kind is Kind.FLOAT and spec.unit:
        return f"{spec.name}_{unit_suffix(spec.unit)}"
    return spec.name


def table_name(topic: str) -> str:
    """The file stem of a topic's table: its last path part (``/controller/cycle`` -> ``cycle``)."""
    return topic.rstrip("/").rsplit("/", 1)[-1]


def _array(spec: FieldSpec, column: NDArray[Any]) -> pa.Array:
    if spec.kind is Kind.OPTIONAL_INT:  # the reader's NO_CYCLE is null (every such field is >= 0)
        return pa.array(column, type=pa.int64(), mask=column == NO_CYCLE)
    if spec.kind is Kind.INT:
        return pa.array(column, type=pa.int64())
    if spec.kind is Kind.FLOAT:
        return pa.array(column, type=pa.float64())
    if spec.kind is Kind.BOOL:
        return pa.array(column, type=pa.bool_())
    if spec.kind is Kind.HEX:
        return pa.array(list(column), type=pa.binary())
    return pa.array(np.asarray(column, dtype=str).tolist(), type=pa.string())


def arrow_table(table: Table, *, hex_data: bool = False) -> pa.Table:
    """``table`` as an Arrow table: ``log_time_ns``, then one column per field (named by
    :func:`column_name`; null where the record had null, NaN floats stay NaN); byte fields
    as binary, or as lower-case hex strings with ``hex_data`` (for CSV)."""
    spec = TOPICS[table.topic]
    arrays = {LOG_TIME: pa.array(table[LOG_TIME], type=pa.int64())}
    for field in spec.fields:
        array = _array(field, table[field.name])
        if hex_data and field.kind is Kind.HEX:
            array = pa.array([bytes(b).hex() for b in table[field.name]], type=pa.string())
        arrays[column_name(field)] = array
    return pa.table(arrays)
