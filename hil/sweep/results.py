"""A sweep's results: one row per point, written to Parquet or CSV, resumable.

Columns, in order: ``point`` (the index), the sweep keys
(:meth:`hil.sweep.spec.Sweep.swept_keys`, each named as the key: ``compensator.gms.attraction``,
``seed``, ``plant.friction.coulomb_scale``), ``status`` (``"ok"`` or ``"error"``), ``error``
(one line, ``""`` if none), ``point_key``, ``fingerprint`` (:func:`fingerprint`), ``engine``,
``software_version``, ``wall_time_s``, then every metric of ``hil analyze``
(:class:`hil.analysis.result.AnalysisResult`) in SI, named by its place in the result:
``tracking.peak_position_error_m``, ``reversals.worst_error_m``, ``timing.cycle_jitter.p99_s``,
``bus.load_worst``; the result's own scalars are ``recording.file``, ``recording.mode``,
``recording.rate_hz``. The per-reversal and per-region lists are left out (``reversals.count``,
``zero_velocity.count`` and the worsts are kept). A metric with no value, and every metric of
a point that failed before it had a result, is null.

Types are fixed by the sweep, whatever the rows hold: integers int64, other numbers float64,
flags bool, text string; a grid axis of integers is int64, of numbers float64, of strings
string, of anything else (lists, tables) its values' JSON as string; random keys are float64.

The file is rewritten whole at each :meth:`ResultsTable.write`, through a temporary file renamed
over it, so an interrupted write leaves the previous file. A re-run reads it back and skips the
points done (status ok, same key, same random draws, same fingerprint: sweep file, base trial
and engine unchanged); failed points run again. A file whose columns are not this sweep's is
refused, never overwritten.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

import hil
from hil.analysis.result import AnalysisResult
from hil.sweep.points import Point, sweep_points
from hil.sweep.spec import Sweep
from kernel.errors import BenchError, ConfigError

__all__ = [
    "FIXED_COLUMNS",
    "SUFFIXES",
    "ResultsTable",
    "Row",
    "check_results_path",
    "error_line",
    "fingerprint",
    "load_done",
    "metric_columns",
    "metric_values",
    "read_results",
    "result_row",
    "results_schema",
    "write_results",
]

Row = dict[str, Any]
"""One results row: column name -> value (None: null)."""

SUFFIXES = (".parquet", ".csv")
FIXED_COLUMNS = (
    "status", "error", "point_key", "fingerprint", "engine", "software_version", "wall_time_s",
)  # fmt: skip
_SCALARS: dict[Any, Any] = {
    bool: pa.bool_(),
    int: pa.int64(),
    float: pa.float64(),
    str: pa.string(),
}


def _metric_fields(cls: type, prefix: str = "") -> Iterator[tuple[str, tuple[str, ...], Any]]:
    """(column, attribute path, arrow type) of every scalar field of result class ``cls``."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if typing.get_origin(hint) in (typing.Union, types.UnionType):
            (hint,) = [a for a in typing.get_args(hint) if a is not type(None)]
        name = f"{prefix}.{f.name}" if prefix else f.name
        if dataclasses.is_dataclass(hint):
            for column, path, kind in _metric_fields(hint, name):  # type: ignore[arg-type]
                yield column, (f.name, *path), kind
        elif typing.get_origin(hint) is not tuple:  # the per-reversal and per-region lists
            kind = pa.string() if typing.get_origin(hint) is Literal else _SCALARS[hint]
            yield (name if prefix else f"recording.{name}"), (f.name,), kind


_METRICS = list(_metric_fields(AnalysisResult))
_METRIC_NAMES = frozenset(column for column, _, _ in _METRICS)


def metric_columns() -> dict[str, Any]:
    """The metric columns, in order, and their arrow types."""
    return {column: kind for column, _, kind in _METRICS}


def metric_values(result: AnalysisResult | None) -> dict[str, Any]:
    """The metric columns of ``result`` (all None for no result)."""
    values: dict[str, Any] = {}
    for column, path, _ in _METRICS:
        value: Any = result
        for name in path:
            value = None if value is None else getattr(value, name)
        values[column] = value
    return values


def _key_type(values: Sequence[Any]) -> tuple[Any, bool]:
    """The arrow type of a grid axis and whether its values are stored as JSON."""
    if all(isinstance(v, bool) for v in values):
        return pa.bool_(), False
    numbers = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
    if len(numbers) == len(values):
        return (pa.int64() if all(isinstance(v, int) for v in values) else pa.float64()), False
    return pa.string(), not all(isinstance(v, str) for v in values)


def _key_types(sweep: Sweep) -> dict[str, tuple[Any, bool]]:
    types_ = {a.key: _key_type(a.values) for a in sweep.grid}
    types_["seed"] = (pa.int64(), False)
    types_ |= {d.key: (pa.float64(), False) for d in sweep.random}
    return {key: types_[key] for key in sweep.swept_keys()}


def results_schema(sweep: Sweep) -> Any:
    """The arrow schema of the sweep's results (columns in order, see the module docstring).

    :raises ConfigError: a sweep key is also the name of a result column.
    """
    fixed: dict[str, Any] = {"status": pa.string(), "error": pa.string()}
    fixed |= {"point_key": pa.string(), "fingerprint": pa.string(), "engine": pa.string()}
    fixed |= {"software_version": pa.string(), "wall_time_s": pa.float64()}
    columns = {"point": pa.int64()}
    for key, (kind, _) in _key_types(sweep).items():
        if key in fixed or key in _METRIC_NAMES or key == "point":
            raise ConfigError(sweep.source, key, "a sweep key that is not a results column")
        columns[key] = kind
    return pa.schema(list((columns | fixed | metric_columns()).items()))


def _encoded(sweep: Sweep, point: Point) -> dict[str, Any]:
    """The point's values as the results file holds them."""
    out = {}
    for key, (kind, as_json) in _key_types(sweep).items():
        value = point.values[key]
        if as_json:
            value = json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)
        elif kind == pa.float64():
            value = float(value)
        out[key] = value
    return out


def error_line(err: BaseException | str) -> str:
    """An error as one line: a bench error's message, else ``Type: message``."""
    if isinstance(err, str):
        text = err
    elif isinstance(err, BenchError):
        text = str(err)
    else:
        text = f"{type(err).__name__}: {err}"
    return " ".join(text.split()) or (type(err).__name__ if not isinstance(err, str) else "")


def result_row(
    sweep: Sweep,
    point: Point,
    *,
    engine: str,
    wall_time_s: float,
    result: AnalysisResult | None = None,
    error: BaseException | str = "",
    fingerprint: str = "",
) -> Row:
    """The row of ``point``: ok with ``result``'s metrics, or an error (one line) with what
    metrics there are (none if ``result`` is None).

    :raises ValueError: neither a result nor an error.
    """
    line = error_line(error)
    if result is None and not line:
        raise ValueError(f"point {point.index}: a row needs a result or an error")
    row: Row = {"point": point.index, **_encoded(sweep, point)}
    row |= {"status": "error" if line else "ok", "error": line, "point_key": point.key}
    row |= {"fingerprint": fingerprint}
    row |= {"engine": engine, "software_version": hil.__version__}
    row |= {"wall_time_s": float(wall_time_s), **metric_values(result)}
    return row


def check_results_path(path: Path) -> Path:
    """``path`` if it ends in ``.parquet`` or ``.csv``.

    :raises ConfigError: naming ``--out``.
    """
    if path.suffix.lower() not in SUFFIXES:
        raise ConfigError(str(path), "--out", "a results file ending in .parquet or .csv")
    return path


def read_results(path: Path, sweep: Sweep) -> list[Row]:
    """The rows of an existing results file of ``sweep``, typed by its schema.

    :raises ConfigError: naming the file and ``--out``: not readable, or not this sweep's
        columns (missing or unexpected ones, or a type that does not convert).
    """
    schema = results_schema(sweep)
    try:
        if check_results_path(path).suffix.lower() == ".parquet":
            table = pq.read_table(path)
        else:
            options = pa_csv.ConvertOptions(
                column_types=schema, null_values=[""], strings_can_be_null=True,
                quoted_strings_can_be_null=False,
            )  # fmt: skip
            table = pa_csv.read_csv(path, convert_options=options)
    except (OSError, pa.ArrowException) as err:
        what = f"a readable results file ({error_line(err)})"
        raise ConfigError(str(path), "--out", what) from err
    missing = [n for n in schema.names if n not in table.column_names]
    unexpected = [n for n in table.column_names if n not in schema.names]
    if missing or unexpected:
        raise ConfigError(
            str(path), "--out",
            f"the results of sweep {sweep.name!r}, but its columns differ (missing: "
            f"{', '.join(missing) or '-'}; unexpected: {', '.join(unexpected) or '-'}); "
            f"give another --out or move the file away",
        )  # fmt: skip
    try:
        table = table.select(schema.names).cast(schema)
    except pa.ArrowException as err:
        raise ConfigError(
            str(path), "--out", f"the column types of sweep {sweep.name!r} ({error_line(err)})"
        ) from err
    rows: list[Row] = table.to_pylist()
    return rows


def write_results(path: Path, rows: Sequence[Mapping[str, Any]], sweep: Sweep) -> None:
    """Write ``rows`` (in the order given) to ``path``, Parquet or CSV by its suffix, through a
    temporary file in the same folder renamed over it (an interrupted write leaves the old
    file)."""
    schema = results_schema(sweep)
    table = pa.Table.from_pylist([{n: r.get(n) for n in schema.names} for r in rows], schema)
    check_results_path(path).parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        if path.suffix.lower() == ".parquet":
            pq.write_table(table, temporary)
        else:
            pa_csv.write_csv(table, temporary)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


class ResultsTable:
    """The results file of a sweep: the rows already there (read at once, refused if not this
    sweep's) and those added, by point key.

    :param path: ``.parquet`` or ``.csv``; need not exist.
    :param fingerprint: what the rows must have been made by to count as done (see
        :func:`fingerprint`): a row of another base trial, sweep file or engine runs again.
    """

    def __init__(self, path: Path, sweep: Sweep, fingerprint: str = "") -> None:
        self.path = check_results_path(path)
        self.sweep = sweep
        self.fingerprint = fingerprint
        self.points = sweep_points(sweep)
        self._rows: dict[str, Row] = {}
        if path.exists():
            for row in read_results(path, sweep):
                self._rows[str(row["point_key"])] = row

    def done(self) -> dict[str, Row]:
        """The rows of the points done: status ok, and the same draws as the sweep's now."""
        done = {}
        for point in self.points:
            row = self._rows.get(point.key)
            if (
                row is not None
                and row["status"] == "ok"
                and row["fingerprint"] == self.fingerprint
                and self._same_draws(row, point)
            ):
                done[point.key] = row
        return done

    def _same_draws(self, row: Row, point: Point) -> bool:
        return all(row[k] == v for k, v in _encoded(self.sweep, point).items())

    def pending(self) -> list[Point]:
        """The points still to run, in order (not done, or failed)."""
        done = self.done()
        return [p for p in self.points if p.key not in done]

    def add(self, row: Row) -> None:
        """Add (or replace) the row of a point."""
        self._rows[str(row["point_key"])] = row

    def rows(self) -> list[Row]:
        """Every row: the sweep's points in order (``point`` their index now), then rows of
        points no longer in the sweep, as they were."""
        ordered = []
        for point in self.points:
            row = self._rows.get(point.key)
            if row is not None:
                ordered.append({**row, "point": point.index})
        keys = {p.key for p in self.points}
        others = [r for k, r in self._rows.items() if k not in keys]
        return ordered + sorted(others, key=lambda r: int(r["point"]))

    def write(self) -> None:
        """Write every row to the file (atomically)."""
        write_results(self.path, self.rows(), self.sweep)


def fingerprint(sweep: Sweep, engine: str) -> str:
    """What decides a point's result besides its values: the sweep file's text, the base
    trial's text and the engine (a SHA-256 prefix)."""
    digest = hashlib.sha256()
    for part in (sweep.text, sweep.base_text, engine):
        digest.update(part.encode("utf-8"))
        digest.update(b"\0")
    return digest.hexdigest()[:16]


def load_done(path: Path, sweep: Sweep) -> dict[str, Row]:
    """The rows of the points an existing results file has done (empty if there is no file):
    status ok, by point key.

    :raises ConfigError: the file is not this sweep's results (see :func:`read_results`).
    """
    return ResultsTable(path, sweep).done() if path.exists() else {}
