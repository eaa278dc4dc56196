"""A ``hil reproduce`` folder read back: the document's matrix its recordings belong to, the
table beside the document's and the checks, as ``hil reproduce`` printed them.

``hil reproduce MATRIX`` records each row's trial into ``FOLDER/TRIAL.mcap``; a folder is taken
for its output when each of its recordings is named after a row's trial of one matrix and was
recorded from that shipped trial as it is (the same kinds, reference, duration, rate, seed,
plant and plant overrides: a trial run with other options is no row of the document's table).
Each row's figures are rebuilt from its recording as the run made them (:func:`analyze`,
:func:`comparison_row`; wall time and speed from the recording's ``run`` metadata); a row
without its recording says so, and the document's statements are judged only when every row
is there (:attr:`Reproduction.missing` counts the rows that are not).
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
    checks: tuple[Check, ...]  # empty while rows are missing
    missing: int = 0  # rows without their recording in the folder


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


_AS_SHIPPED = (
    "plant", "plant_overrides", "controller_kind", "compensator_kind", "reference_kind",
    "reference", "duration", "rate", "seed", "dob", "feedforward_kind",
)  # fmt: skip
"""The resolved trial's keys that must be the shipped trial's for a recording to be its row."""


def _as_shipped(series: RecordingSeries, trial: str) -> bool:
    """The recording is of the shipped ``trial``, unchanged by command-line options."""
    from hil.analysis.compare import resolved_trial
    from hil.trial.prepare import resolved_spec
    from hil.trial.spec import load_trial

    recorded = resolved_trial(series.recording)
    if series.recording.metadata.get("trial", {}).get("name") != trial:
        return False
    shipped = resolved_spec(load_trial(trial))
    return all(recorded.get(key) == shipped.get(key) for key in _AS_SHIPPED)


def reproduction(series: Sequence[RecordingSeries]) -> Reproduction | None:
    """The matrix whose rows' trials the recordings of a folder are (each file named after its
    row and recorded from the shipped trial), with the rebuilt results; None if the folder is
    no reproduce output."""
    by_stem = {s.recording.path.stem: s for s in series}
    for matrix in MATRICES.values():
        trials = {r.trial for r in matrix.rows}
        if by_stem and set(by_stem) <= trials and all(_as_shipped(by_stem[t], t) for t in by_stem):
            results = tuple(_result(matrix, r.trial, by_stem.get(r.trial)) for r in matrix.rows)
            missing = len(trials) - len(by_stem)
            checks = () if missing else tuple(matrix.checks(list(results)))
            return Reproduction(matrix, results, matrix.table(list(results)), checks, missing)
    return None
