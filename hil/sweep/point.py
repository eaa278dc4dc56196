"""One point of a sweep: a trial run on an engine, analysed, as a picklable outcome.

:func:`run_point` is what a Dask worker runs (:mod:`hil.sweep.cluster`); it never raises for
what a point can get wrong (a value the plant refuses, a trial that aborts, an error of the
bench): the outcome then has ``status = "error"`` and the one-line reason, and the sweep goes
on. Engines: ``direct`` (:mod:`hil.trial.direct`, in the worker's process) and ``lockstep``
(:mod:`hil.trial.runner`: the worker is the controller, the emulated drive a child process of
its own, on a bus port of its own).
"""

from __future__ import annotations

import math
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from hil.analysis.compare import ComparisonRow, comparison_row
from hil.analysis.contour import recording_contour
from hil.analysis.flat import JsonValue
from hil.analysis.report import analyze
from hil.link.cyclic import StopSignal
from hil.trial.spec import TrialSpec
from kernel.errors import BenchError

__all__ = ["ENGINES", "Engine", "PointOutcome", "PointTask", "run_point"]

Engine = Literal["direct", "lockstep"]
ENGINES: tuple[Engine, ...] = ("direct", "lockstep")


@dataclass(frozen=True)
class PointTask:
    """What one point runs: ``spec`` on ``engine``; recorded to ``output`` when given (a
    lockstep point always records: to a temporary file that is removed when none is given);
    ``spin_window`` [s] for the lockstep bus (0 when trials share the cores)."""

    index: int
    key: str
    spec: TrialSpec
    engine: Engine = "direct"
    output: Path | None = None
    force: bool = False
    spin_window: float | None = None


@dataclass(frozen=True)
class PointOutcome:
    """What a point came to: ``status`` ``"ok"``, ``"error"`` (``error`` says why, one
    line) or ``"cancelled"`` (not run: the sweep was stopped before it started); the analysis
    (``hil analyze --json``'s flat dict, SI) and the comparison row when the trial ran; its
    wall time [s] and speed (simulated over wall time of the cycles)."""

    index: int
    key: str
    engine: Engine
    status: Literal["ok", "error", "cancelled"]
    error: str = ""
    wall_time_s: float = math.nan
    real_time_factor: float = math.nan
    cycles: int = 0
    planned_cycles: int = 0
    output: str = ""
    metrics: dict[str, JsonValue] = field(default_factory=dict)
    comparison: ComparisonRow | None = None


def run_point(task: PointTask, stop: StopSignal | None = None) -> PointOutcome:
    """Run ``task``'s trial, analyse it; every failure becomes an error outcome."""
    started = time.perf_counter()
    try:
        return _run(task, stop, started)
    except BenchError as err:
        return _failed(task, str(err), started)
    except Exception as err:  # a bug must not end the sweep: the row says what it was
        where = traceback.extract_tb(err.__traceback__)[-1]
        why = f"{type(err).__name__}: {err} ({Path(where.filename).name}:{where.lineno})"
        return _failed(task, why, started)


def _failed(task: PointTask, why: str, started: float) -> PointOutcome:
    first = why.strip().splitlines()[0] if why.strip() else "failed"
    return PointOutcome(
        task.index, task.key, task.engine, "error", first, time.perf_counter() - started
    )


def _run(task: PointTask, stop: StopSignal | None, started: float) -> PointOutcome:
    from hil.bus import BusConfig
    from hil.recording.reader import read_recording
    from hil.trial.direct import run_direct
    from hil.trial.prepare import prepare_trial
    from hil.trial.runner import execute_trial

    with tempfile.TemporaryDirectory(prefix="hil-point-") as scratch:
        output = task.output or Path(scratch) / f"point-{task.index}.mcap"
        bus = BusConfig.for_trial()
        if task.spin_window is not None:
            bus = bus.with_extra(spin_window=task.spin_window)
        prepared = prepare_trial(task.spec, output=output, force=task.force, bus_config=bus)
        if task.engine == "direct":
            run = run_direct(prepared, record=task.output is not None, stop=stop)
            result, recording = run.result, run.recording
        else:
            result = execute_trial(prepared, stop=stop)
            recording = read_recording(output)
        report = analyze(recording, bitrate=bus.bitrate)
        comparison = comparison_row(recording, report)
        contour = recording_contour(recording)
    metrics = report.as_dict()
    if contour is not None:  # a two-axis circle: its contour figures (hil reproduce xy)
        metrics["contour"] = contour.as_dict()
    if task.output is None:
        metrics["file"] = ""  # a scratch file, gone
    # only a completed trial's figures are a result: any other row says how it ended
    error = "" if result.outcome.completed else result.outcome.describe()
    return PointOutcome(
        index=task.index,
        key=task.key,
        engine=task.engine,
        status="error" if error else "ok",
        error=error,
        wall_time_s=time.perf_counter() - started,
        real_time_factor=result.real_time_factor,
        cycles=result.cycles,
        planned_cycles=result.planned_cycles,
        output=str(task.output or ""),
        metrics=metrics,
        comparison=comparison,
    )
