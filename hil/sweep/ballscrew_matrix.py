"""000's ball-screw experiments beside the document: the max tracking error without and with
the sinc compensator (H. Zhu, H. Fujimoto, section 4).

Each experiment is a pair of shipped trials on the emulated ``ballscrew-x`` stage with 000's
control structure (PTC feedforward, a PID for 20 Hz, an 80 Hz DOB on the motor velocity),
without (``-none``) and with (``-sinc``) compensation: the 10 mm sine at 1 m/min (000: 4.2 ->
0.92 um) and at 5 m/min (8.2 -> 1.98 um), and a P2P stop (3.86 -> 1.55 um "at the P2P
region"). The figure is the max tracking error over the trial (``peak_position_error_m``), for
P2P the max error of the P2P zero-velocity region (``p2p_position_error_m``: the cycles the
recorded pattern labels P2P, widened by the analysis's 0.1 s). The checks: the error grows
from 1 to 5 m/min without compensation; each improvement factor is within x1.5 of 000's;
every figure within x2 of 000's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hil.sweep.matrix import Check, DocumentRow, MatrixResult, cell, layout

STRUCTURE = "PTC+PID+DOB"

NONE, SINC = "no compensation", "sinc"
SLOW, FAST, P2P = "sine 1 m/min", "sine 5 m/min", "P2P at 1 m/min"

BALLSCREW_EXPERIMENTS: tuple[DocumentRow, ...] = (
    DocumentRow("ballscrew-x-1mpm-none", STRUCTURE, NONE, 4.2, experiment=SLOW),
    DocumentRow("ballscrew-x-1mpm-sinc", STRUCTURE, SINC, 0.92, experiment=SLOW),
    DocumentRow("ballscrew-x-5mpm-none", STRUCTURE, NONE, 8.2, experiment=FAST),
    DocumentRow("ballscrew-x-5mpm-sinc", STRUCTURE, SINC, 1.98, experiment=FAST),
    DocumentRow("ballscrew-x-p2p-none", STRUCTURE, NONE, 3.86, experiment=P2P, region="P2P"),
    DocumentRow("ballscrew-x-p2p-sinc", STRUCTURE, SINC, 1.55, experiment=P2P, region="P2P"),
)
"""000 section 4, max tracking errors [um] without and with compensation (for P2P: in the
P2P region, the zero-velocity region of the stop widened by the analysis's 0.1 s)."""

FACTOR_RATIO = 1.5
"""How far an improvement factor may be from 000's (either way)."""
FIGURE_RATIO = 2.0
"""How far a figure may be from 000's (either way)."""


def _by(results: Sequence[MatrixResult], experiment: str, strategy: str) -> MatrixResult | None:
    for r in results:
        if r.row.experiment == experiment and r.row.strategy == strategy and r.measured is not None:
            return r
    return None


def _within(measured: float, document: float, ratio: float) -> bool:
    return math.isfinite(measured) and 1.0 / ratio <= measured / document <= ratio


def check_ballscrew(results: Sequence[MatrixResult]) -> list[Check]:
    """The statements of 000 section 4 the reproduction must keep."""
    checks: list[Check] = []
    slow, fast = (
        _by(results, "sine 1 m/min", "no compensation"),
        _by(results, "sine 5 m/min", "no compensation"),
    )
    if slow is not None and fast is not None:
        checks.append(
            Check(
                f"without compensation the error grows from 1 to 5 m/min "
                f"({slow.position_um:.2f} -> {fast.position_um:.2f} um; 000: 4.2 -> 8.2 um)",
                fast.position_um > slow.position_um,
            )
        )
    experiments = list(dict.fromkeys(r.row.experiment for r in results))
    for experiment in experiments:
        none, sinc = _by(results, experiment, NONE), _by(results, experiment, SINC)
        if none is None or sinc is None:
            continue
        ours = none.position_um / sinc.position_um
        theirs = none.row.position_um / sinc.row.position_um
        checks.append(
            Check(
                f"{experiment}: sinc improves the max tracking error x{ours:.2f} "
                f"(000: x{theirs:.2f}), within x{FACTOR_RATIO:g} of 000's",
                _within(ours, theirs, FACTOR_RATIO),
            )
        )
    for r in results:
        if r.measured is None:
            continue
        checks.append(
            Check(
                f"{r.row.experiment} {r.row.strategy}: {r.position_um:.2f} um within "
                f"x{FIGURE_RATIO:g} of 000's {r.row.position_um:g} um "
                f"(x{r.position_um / r.row.position_um:.2f})",
                _within(r.position_um, r.row.position_um, FIGURE_RATIO),
            )
        )
    return checks


def ballscrew_table(results: Sequence[MatrixResult], *, markdown: bool = False) -> str:
    """The measured rows beside 000's (µm)."""
    lines: list[tuple[str, ...]] = [
        ("experiment", "compensation", "max error [um]", "000 [um]", "run [s]")
    ]
    for r in results:
        lines.append(
            (
                r.row.experiment,
                r.row.strategy + (f" (failed: {r.error})" if r.measured is None else ""),
                cell(r.position_um, ".2f"),
                f"{r.row.position_um:g}",
                f"{r.wall_time_s:.1f}",
            )
        )
    return layout(lines, markdown=markdown)


def ballscrew_json(result: MatrixResult) -> tuple[dict[str, float | None], dict[str, float]]:
    """A row's figure in SI (ours, 000's), under the same key."""
    key = "p2p_position_error_m" if result.row.region == "P2P" else "peak_position_error_m"
    ours = None if math.isnan(result.position_um) else result.position_um * 1e-6
    return {key: ours}, {key: round(result.row.position_um * 1e-6, 12)}  # um, printed to 0.01
