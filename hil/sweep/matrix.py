"""Experiment matrices of the source documents, run as the points of a sweep on Dask.

``hil reproduce hapticmaster`` runs 002's Table 7.1 on the emulated HapticMaster: PD control
without compensation and with the classic, one-sided arctan, LuGre and GMS compensators, PID
control without compensation and with GMS. Each row is a shipped trial, run as one task on a
Dask cluster (:mod:`hil.sweep.cluster`: local by default, or the one at a scheduler address) on
either engine: ``lockstep`` (the worker is the controller, the emulated drive a process of its
own on a bus port of its own) or ``direct`` (stepped in the worker; the same figures). A
lockstep trial is two processes that take turns (controller, then drive), each polling its
socket while the other works; so by default a local cluster has one worker per pair of cores
(the OS places them; nothing is pinned), where each trial runs at its full speed. More workers
than core pairs share: a waiting side then sleeps instead of polling (spin window 0), because
polling sides would take the cores from each other's trials. Each worker reads its own
recording back, in parallel with the others.

The velocity column of Table 7.1 is compared with the peak velocity error around the velocity
reversals (±0.1 s): 002's velocity figures are the zoomed reversals, and over the whole trial
the peak is the tacho ripple at full speed, the same for every compensator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from hil.analysis.compare import ComparisonRow
from hil.recording.errors import RecordingExistsError
from hil.sweep.cluster import available_cores
from hil.sweep.point import Engine
from hil.trial.spec import load_trial
from kernel.errors import BenchError, ConfigError


@dataclass(frozen=True)
class DocumentRow:
    """A row of a document's result table: the trial that reproduces it and its values."""

    trial: str
    feedback: str  # "PD" or "PID", or the document's control structure
    strategy: str  # the document's name for the compensation
    position_um: float  # peak position error [um] (or the figure ``figure`` names)
    velocity_mm_s: float = math.nan  # peak velocity error [mm/s]; NaN: the document gives none
    experiment: str = ""  # the document's experiment (reference), when it has several
    region: str = ""  # the figure is the max error in the zero-velocity regions of this
    # pattern ("P2P", ...) instead of over the whole trial


HAPTICMASTER_TABLE_7_1: tuple[DocumentRow, ...] = (
    DocumentRow("hapticmaster-pd-none", "PD", "no compensation", 140.0, 2.7),
    DocumentRow("hapticmaster-pd-classic", "PD", "classic", 43.0, 5.3),
    DocumentRow("hapticmaster-pd-one-sided-arctan", "PD", "one-sided arctan", 19.0, 0.6),
    DocumentRow("hapticmaster-pd-lugre", "PD", "LuGre", 19.0, 1.5),
    DocumentRow("hapticmaster-pd-gms", "PD", "GMS", 18.0, 0.5),
    DocumentRow("hapticmaster-pid-none", "PID", "no compensation", 56.0, 1.8),
    DocumentRow("hapticmaster-pid-gms", "PID", "GMS", 12.0, 0.5),
)
"""002 Table 7.1, peak tracking errors on the HapticMaster z axis."""

FACTOR = 2.0
"""How far a PD row may be from the document (either way) and still agree."""


@dataclass(frozen=True)
class MatrixResult:
    """A document row and what the bench measured for it (None if its trial failed), with the
    trial's whole analysis (``hil analyze --json``'s flat dict)."""

    row: DocumentRow
    measured: ComparisonRow | None
    wall_time_s: float
    error: str = ""
    real_time_factor: float = math.nan
    """Simulated over wall time of the trial's cycle loop, as its recording says."""
    metrics: Mapping[str, object] = field(default_factory=dict)

    @property
    def position_um(self) -> float:
        """The row's position figure [um]: the peak error over the trial, or over the
        zero-velocity regions of the row's pattern (NaN if there is none)."""
        m = self.measured
        if m is None:
            return math.nan
        if not self.row.region:
            return m.peak_position_error_m * 1e6
        regions = self.metrics.get("zero_velocity_regions")
        errors = [
            float(r["peak_error_m"])
            for r in (regions if isinstance(regions, list) else [])
            if isinstance(r, dict) and r.get("pattern") == self.row.region
            and isinstance(r.get("peak_error_m"), int | float)
        ]  # fmt: skip
        return max(errors) * 1e6 if errors else math.nan

    @property
    def velocity_mm_s(self) -> float:
        m = self.measured
        return math.nan if m is None else m.reversal_velocity_error_m_per_s * 1e3


@dataclass(frozen=True)
class Check:
    """A statement of the document the reproduced table must keep, and whether it does."""

    statement: str
    holds: bool


Progress = Callable[[MatrixResult], None]


def run_matrix(
    rows: Sequence[DocumentRow],
    folder: Path,
    *,
    jobs: int | None = None,
    force: bool = False,
    progress: Progress | None = None,
    engine: Engine = "lockstep",
    scheduler: str | None = None,
) -> list[MatrixResult]:
    """Run every row's trial into ``folder/TRIAL.mcap`` on ``engine``, as the points of a
    sweep on Dask (:mod:`hil.sweep.cluster`): a local cluster of ``jobs`` workers (default
    one per pair of cores for lockstep, one per core for direct) or the cluster at
    ``scheduler``. A trial that fails gives a row with its error; an existing recording is
    an error unless ``force``."""
    from hil.sweep.cluster import dask_client, default_workers, run_tasks
    from hil.sweep.point import PointOutcome, PointTask

    if jobs is not None and jobs < 1:
        raise ConfigError("reproduce", "jobs", f"at least 1, got {jobs}")
    folder = folder.resolve()  # the same path on every worker
    folder.mkdir(parents=True, exist_ok=True)
    outputs = {r.trial: folder / f"{r.trial}.mcap" for r in rows}
    if not force:
        for path in outputs.values():
            if path.exists():
                raise RecordingExistsError(path, "exists")
    workers = default_workers(engine) if jobs is None else jobs
    # lockstep trials beyond a pair of cores each share the cores: their waits sleep
    shared = engine == "lockstep" and 2 * workers > available_cores()
    results: dict[str, MatrixResult] = {}
    tasks = []
    for index, row in enumerate(rows):
        try:
            spec = load_trial(row.trial)
        except BenchError as err:
            results[row.trial] = MatrixResult(row, None, 0.0, str(err))
            continue
        output = outputs[row.trial]
        spin = 0.0 if shared else None
        tasks.append(PointTask(index, row.trial, spec, engine, output, force, spin))
    by_trial = {r.trial: r for r in rows}

    def done(outcome: PointOutcome) -> None:
        row = by_trial[outcome.key]
        measured = outcome.comparison if outcome.status == "ok" else None
        results[row.trial] = result = MatrixResult(
            row, measured, outcome.wall_time_s, outcome.error, outcome.real_time_factor,
            outcome.metrics,
        )  # fmt: skip
        if progress is not None:
            progress(result)

    if tasks:
        with dask_client(scheduler, workers, engine, dashboard=False) as client:
            if not run_tasks(client, tasks, done):
                raise KeyboardInterrupt
    return [results[r.trial] for r in rows]


def _by(results: Sequence[MatrixResult], feedback: str, strategy: str) -> MatrixResult | None:
    for r in results:
        if r.row.feedback == feedback and r.row.strategy == strategy and r.measured is not None:
            return r
    return None


def check_table_7_1(results: Sequence[MatrixResult]) -> list[Check]:
    """The orderings of 002 Table 7.1 the reproduction must keep (velocity: at reversals)."""
    checks: list[Check] = []
    pd = [r for r in results if r.row.feedback == "PD" and r.measured is not None]
    none = _by(results, "PD", "no compensation")
    classic = _by(results, "PD", "classic")
    gms = _by(results, "PD", "GMS")
    pid_none = _by(results, "PID", "no compensation")
    pid_gms = _by(results, "PID", "GMS")
    if none is not None:
        for r in pd:
            if r is not none:
                checks.append(
                    Check(
                        f"PD {r.row.strategy} lowers PD's peak position error "
                        f"({r.position_um:.1f} < {none.position_um:.1f} um)",
                        r.position_um < none.position_um,
                    )
                )
    if classic is not None and none is not None:
        others = [r for r in pd if r is not classic]
        checks.append(
            Check(
                f"PD classic has the largest peak velocity error at the reversals "
                f"({classic.velocity_mm_s:.2f} mm/s), above PD without compensation "
                f"({none.velocity_mm_s:.2f} mm/s)",
                all(classic.velocity_mm_s > r.velocity_mm_s for r in others),
            )
        )
    if gms is not None:
        others = [r for r in pd if r is not gms]
        checks.append(
            Check(
                f"PD GMS has PD's lowest peak position error ({gms.position_um:.1f} um)",
                all(gms.position_um < r.position_um for r in others),
            )
        )
        checks.append(
            Check(
                f"PD GMS has PD's lowest peak velocity error at the reversals "
                f"({gms.velocity_mm_s:.2f} mm/s)",
                all(gms.velocity_mm_s < r.velocity_mm_s for r in others),
            )
        )
    if pid_gms is not None and gms is not None and pid_none is not None:
        checks.append(
            Check(
                f"PID GMS ({pid_gms.position_um:.1f} um, {pid_gms.velocity_mm_s:.2f} mm/s) beats "
                f"PD GMS ({gms.position_um:.1f} um, {gms.velocity_mm_s:.2f} mm/s) and PID "
                f"without compensation ({pid_none.position_um:.1f} um, "
                f"{pid_none.velocity_mm_s:.2f} mm/s)",
                # lower position errors than both; velocity: 002 has PID GMS and PD GMS level
                # (0.5 mm/s), below PID without compensation
                pid_gms.position_um < min(gms.position_um, pid_none.position_um)
                and pid_gms.velocity_mm_s <= gms.velocity_mm_s
                and pid_gms.velocity_mm_s < pid_none.velocity_mm_s,
            )
        )
    for r in pd:
        for what, measured, document, unit in (
            ("position", r.position_um, r.row.position_um, "um"),
            ("velocity", r.velocity_mm_s, r.row.velocity_mm_s, "mm/s"),
        ):
            ratio = measured / document
            checks.append(
                Check(
                    f"PD {r.row.strategy} {what} within a factor {FACTOR:g} of Table 7.1 "
                    f"({measured:.3g} vs {document:g} {unit}, x{ratio:.2f})",
                    1.0 / FACTOR <= ratio <= FACTOR,
                )
            )
    return checks


def cell(value: float, fmt: str) -> str:
    """``value`` formatted, or n/a for NaN."""
    return "n/a" if math.isnan(value) else format(value, fmt)


def matrix_table(results: Sequence[MatrixResult], *, markdown: bool = False) -> str:
    """The measured rows beside the document's (µm, mm/s at the reversals)."""
    header = ("control", "compensation", "position [um]", "Table 7.1", "velocity [mm/s]",
              "Table 7.1", "run [s]")  # fmt: skip
    lines: list[tuple[str, ...]] = [header]
    for r in results:
        lines.append(
            (
                r.row.feedback,
                r.row.strategy + (f" (failed: {r.error})" if r.measured is None else ""),
                cell(r.position_um, ".1f"),
                f"{r.row.position_um:g}",
                cell(r.velocity_mm_s, ".2f"),
                f"{r.row.velocity_mm_s:g}",
                f"{r.wall_time_s:.1f}",
            )
        )
    return layout(lines, markdown=markdown)


def layout(lines: Sequence[Sequence[str]], *, markdown: bool = False) -> str:
    """Rows of cells (the first the header) as aligned text or a Markdown table."""
    header = lines[0]
    if markdown:
        out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        out += ["| " + " | ".join(line) + " |" for line in lines[1:]]
        return "\n".join(out)
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)).rstrip()
        for line in lines
    )


def table_7_1_json(result: MatrixResult) -> tuple[dict[str, float | None], dict[str, float]]:
    """A Table 7.1 row's figures in SI (ours, the document's), under the same keys."""
    ours = {
        "peak_position_error_m": None
        if math.isnan(result.position_um)
        else result.position_um * 1e-6,
        "reversal_velocity_error_m_per_s": (
            None if math.isnan(result.velocity_mm_s) else result.velocity_mm_s * 1e-3
        ),
    }
    document = {
        "peak_position_error_m": round(result.row.position_um * 1e-6, 12),
        "reversal_velocity_error_m_per_s": round(result.row.velocity_mm_s * 1e-3, 9),
    }
    return ours, document
