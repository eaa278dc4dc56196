"""The documents' experiment matrices that ``hil reproduce`` runs: rows, checks, table, JSON."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hil.sweep.ballscrew_matrix import (
    BALLSCREW_EXPERIMENTS,
    ballscrew_json,
    ballscrew_table,
    check_ballscrew,
)
from hil.sweep.matrix import (
    HAPTICMASTER_TABLE_7_1,
    Check,
    DocumentRow,
    MatrixResult,
    check_table_7_1,
    matrix_table,
    table_7_1_json,
)
from hil.sweep.xy_matrix import XY_ROWS, check_xy, xy_json, xy_table

__all__ = ["MATRICES", "Matrix"]


@dataclass(frozen=True)
class Matrix:
    """A document's matrix: its rows (one trial each), the statements it must keep, its
    table beside the document, and each row's figures in SI (ours, the document's)."""

    name: str
    source: str
    rows: tuple[DocumentRow, ...]
    checks: Callable[[Sequence[MatrixResult]], list[Check]]
    table: Callable[..., str]
    figures: Callable[[MatrixResult], tuple[dict[str, float | None], dict[str, float]]]


MATRICES: dict[str, Matrix] = {
    m.name: m
    for m in (
        Matrix(
            "hapticmaster", "002 Table 7.1", HAPTICMASTER_TABLE_7_1, check_table_7_1,
            matrix_table, table_7_1_json,
        ),
        Matrix(
            "ballscrew", "000 section 4", BALLSCREW_EXPERIMENTS, check_ballscrew,
            ballscrew_table, ballscrew_json,
        ),
        Matrix("xy", "001 Tables 5 and 6", XY_ROWS, check_xy, xy_table, xy_json),
    )
}  # fmt: skip
