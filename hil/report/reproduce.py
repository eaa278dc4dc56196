"""A ``hil reproduce`` folder read back: the document's matrix its recordings belong to, the
table beside the document's and the checks, as ``hil reproduce`` printed them.

``hil reproduce MATRIX`` records each row's trial into ``FOLDER/TRIAL.mcap``; a folder whose
recordings are all named after the trials of one matrix is taken for its output. Each row's
figures are rebuilt from its recording as the run made them (:func:`analyze`,
:func:`comparison_row`; wall time and speed from the recording's ``run`` metadata); a row
without its recording counts as a failed trial.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from hil.plots.series import RecordingSeries
from hil.sweep.documents import MATRICES, Matrix
from hil.sweep.matrix import Check, MatrixResult

__all__ = ["MISSING", "Reproduction", "reproduction"]

MISSING = "no recording in the folder"
"""The error of a row whose recording the folder lacks."""


@dataclass(frozen=True)
class Reproduction:
    """A reproduce folder's matrix, its rows' results, table (text) and checks."""

    matrix: Matrix
    results: tuple[MatrixResult, ...]
    table: str
    checks: tuple[Check, ...]


def _float(run: Mapping[str, str], key: str) -> float:
    try:
        return float(run[key])
    except (KeyError, ValueError):
        return math.nan


def _result(matrix: Matrix, trial: str, series: RecordingSeries | None) -> MatrixResult:
    row = next(r for r in matrix.rows if r.trial == trial)
    if series is None:
        return MatrixResult(row, None, 0.0, MISSING)
    from hil.analysis.compare import comparison_row

    run = series.recording.metadata.get("run", {})
    wall = _float(run, "wall_time_s")
    return MatrixResult(
        row,
        comparison_row(series.recording, series.analysis),
        0.0 if math.isnan(wall) else wall,
        run.get("aborted", ""),
        _float(run, "real_time_factor"),
        series.analysis.as_dict(),
    )


def reproduction(series: Sequence[RecordingSeries]) -> Reproduction | None:
    """The matrix whose trials the recordings of a folder are (each file named after one of
    its rows), with the rebuilt results; None if the folder is no reproduce output."""
    by_stem = {s.recording.path.stem: s for s in series}
    for matrix in MATRICES.values():
        trials = {r.trial for r in matrix.rows}
        if by_stem and set(by_stem) <= trials:
            results = tuple(_result(matrix, r.trial, by_stem.get(r.trial)) for r in matrix.rows)
            return Reproduction(
                matrix, results, matrix.table(list(results)), tuple(matrix.checks(list(results)))
            )
    return None
