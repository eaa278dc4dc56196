"""``hil sweep``: a sweep file's points as trials on a Dask cluster, one results row each.

The sweep and every point's trial are checked before a worker starts (a typo fails at once, in
one line). Then the points not yet done in ``--out`` run as Dask tasks; each finished point's
row goes into the results file (rewritten atomically every few seconds and at the end), so a
re-run with the same ``--out`` skips what is done, and Ctrl-C (or SIGTERM) stops the points in
flight at a cycle boundary and keeps what finished.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, cast

import click

from hil.cli.cluster_options import engine_option, scheduler_option
from hil.cli.common import friendly_errors
from hil.cli.progress import ProgressLine
from hil.cli.signals import interruptible

if TYPE_CHECKING:
    from hil.sweep.point import Engine
    from hil.sweep.points import Point
    from hil.sweep.results import ResultsTable
    from hil.sweep.spec import Sweep
    from hil.sweep.trials import PointTrial

WRITE_EVERY_S = 5.0
"""[s] how often the results file is rewritten while points finish."""


def _recording(folder: Path, sweep_name: str, index: int) -> Path:
    """``folder/SWEEP-INDEX.mcap``, or the first ``-N`` after it that does not exist (a point
    run again never overwrites its earlier recording)."""
    path = folder / f"{sweep_name}-{index:05d}.mcap"
    n = 2
    while path.exists():
        path = folder / f"{sweep_name}-{index:05d}-{n}.mcap"
        n += 1
    return path


@click.command("sweep")
@click.argument("sweep_name", metavar="SWEEP")
@engine_option("direct")
@scheduler_option
@click.option(
    "--workers", type=click.IntRange(min=1), default=None,
    help="local worker processes [default: direct one per core, lockstep one per pair]",
)  # fmt: skip
@click.option(
    "--out", "output", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="results file, .parquet or .csv [default: recordings/sweeps/SWEEP.parquet]; "
    "points it already has (status ok) are not run again",
)  # fmt: skip
@click.option(
    "--record", "record_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="also record every point to DIR/SWEEP-INDEX.mcap (never overwriting)",
)  # fmt: skip
@click.option(
    "--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="draw the metric over the swept axes into DIR",
)  # fmt: skip
@click.option(
    "--metric", default="tracking.peak_position_error_m", show_default=True,
    help="the results column --plot draws",
)  # fmt: skip
@click.option("--format", "fmt", type=click.Choice(["png", "svg"]), default="png")
@friendly_errors
@interruptible
def sweep_command(
    sweep_name: str,
    engine: str,
    scheduler: str | None,
    workers: int | None,
    output: Path | None,
    record_dir: Path | None,
    plot_dir: Path | None,
    metric: str,
    fmt: str,
) -> None:
    """Run SWEEP (a shipped sweep name or a .toml file: a base trial, a grid over its keys,
    seeds and random draws) on Dask: a local cluster by default, or the one at --scheduler.
    Exit status 1 if a point failed (its row says why), 130 / 143 if SIGINT / SIGTERM stopped
    it."""
    from hil.sweep.results import ResultsTable, fingerprint, metric_columns
    from hil.sweep.spec import load_sweep
    from hil.sweep.trials import check_sweep

    if scheduler is not None and workers is not None:
        raise click.BadParameter("give --scheduler or --workers, not both", param_hint="--workers")
    sweep = load_sweep(sweep_name)
    if plot_dir is not None and metric not in metric_columns():
        raise click.BadParameter(f"{metric!r} is no metric column", param_hint="--metric")
    output = output or Path("recordings") / "sweeps" / f"{sweep.name}.parquet"
    # refuses another sweep's file before anything runs
    table = ResultsTable(output, sweep, fingerprint(sweep, engine))
    checked = check_sweep(sweep)
    _check_engine(sweep, checked, engine)
    pending = table.pending()
    click.echo(
        f"sweep {sweep.name}: {sweep.size()} points, {sweep.size() - len(pending)} already in "
        f"{output}, {len(pending)} to run on the {engine} engine"
    )
    record = None if record_dir is None else record_dir.resolve()  # the same on every worker
    by_key = {c.point.key: c for c in checked}
    try:
        completed = _run(
            sweep, table, by_key, pending, cast("Engine", engine), scheduler, workers, record
        )
    finally:
        if table.rows():
            table.write()  # whatever happened: what finished is kept
    current = {p.key for p in table.points}
    rows = [r for r in table.rows() if r["point_key"] in current]
    failed = [r for r in rows if r["status"] != "ok"]
    click.echo(f"results: {output} ({len(rows) - len(failed)} ok, {len(failed)} failed)")
    for row in failed[:5]:
        click.echo(f"  point {row['point']}: {row['error']}")
    if plot_dir is not None:
        from hil.sweep.plot import plot_sweep

        paths = plot_sweep(rows, sweep, metric, plot_dir, fmt)
        for path in paths:
            click.echo(f"plot: {path}")
        if not paths:
            click.echo(f"plot: no values of {metric} to draw")
    if not completed:
        click.echo("stopped: run the same command again to go on")
        raise KeyboardInterrupt  # the status of the signal that stopped it (interruptible)
    if failed:
        raise click.ClickException(f"{len(failed)} of {len(rows)} points failed")


def _check_engine(sweep: Sweep, checked: list[PointTrial], engine: str) -> None:
    """Both engines run emulated drives in lockstep: refuse a point that is not that."""
    from hil.link.mode import Mode
    from kernel.errors import ConfigError

    for c in checked:
        spec = c.spec
        if spec is None:
            continue
        if spec.bus is not None:
            raise ConfigError(sweep.source, "base", "a trial on the emulated drive (no [bus])")
        if spec.mode is not Mode.LOCKSTEP:
            where = f"point {c.point.index}: mode {spec.mode.value!r}"
            raise ConfigError(sweep.source, "mode", f"lockstep trials for a sweep ({where})")


def _run(
    sweep: Sweep,
    table: ResultsTable,
    checked: dict[str, PointTrial],
    pending: list[Point],
    engine: Engine,
    scheduler: str | None,
    workers: int | None,
    record_dir: Path | None,
) -> bool:
    """Run the pending points; False if stopped. Points whose trial was refused get their
    row at once."""
    from hil.sweep.cluster import available_cores, dask_client, run_tasks
    from hil.sweep.point import PointOutcome, PointTask
    from hil.sweep.results import result_row

    progress = ProgressLine(sweep.name, len(pending), "points")
    counts = {"done": 0, "failed": 0}

    def count(ok: bool) -> None:
        counts["done"] += 1
        counts["failed"] += 0 if ok else 1
        progress.update(counts["done"], failed=counts["failed"])

    points: dict[int, Point] = {}
    tasks: list[PointTask] = []
    mark = table.fingerprint
    for point in pending:
        trial = checked[point.key]
        if trial.spec is None:
            row = result_row(
                sweep, point, engine=engine, wall_time_s=0.0, error=trial.error, fingerprint=mark
            )
            table.add(row)
            count(ok=False)
            continue
        output = None if record_dir is None else _recording(record_dir, sweep.name, point.index)
        points[point.index] = point
        tasks.append(PointTask(point.index, point.key, trial.spec, engine, output))
    if not tasks:
        return True
    if scheduler is None and engine == "lockstep":
        n = workers or max(1, available_cores() // 2)
        if 2 * n > available_cores():  # trials share the cores: their waits sleep
            tasks = [replace(t, spin_window=0.0) for t in tasks]
    writes = _Writes(table)

    def done(outcome: PointOutcome) -> None:
        point = points[outcome.index]
        try:
            from hil.analysis.result import AnalysisResult

            result = AnalysisResult.from_dict(outcome.metrics) if outcome.metrics else None
            error = outcome.error
        except Exception as err:  # e.g. a worker of another version: the row says so
            result, error = None, f"the point's result could not be read: {err}"
        row = result_row(
            sweep, point, engine=engine, wall_time_s=outcome.wall_time_s, result=result,
            error=error, fingerprint=mark,
        )  # fmt: skip
        table.add(row)
        count(row["status"] == "ok")
        writes.maybe()

    logging.getLogger("distributed").setLevel(logging.ERROR)
    try:
        with dask_client(scheduler, workers, engine) as client:
            workers_now = len(client.scheduler_info()["workers"])
            click.echo(f"dashboard: {client.dashboard_link}; {workers_now} workers")
            finished = run_tasks(client, tasks, done)
            progress.finish(always=True)
            return finished
    except KeyboardInterrupt:  # before the tasks were submitted
        return False


class _Writes:
    """Rewrites the results file while points finish: every ``WRITE_EVERY_S`` seconds, and
    never more than a twentieth of the time (a large table takes a while to write)."""

    def __init__(self, table: ResultsTable) -> None:
        self.table = table
        self.interval = WRITE_EVERY_S
        self.next = time.monotonic() + self.interval

    def maybe(self) -> None:
        now = time.monotonic()
        if now < self.next:
            return
        self.table.write()
        took = time.monotonic() - now
        self.interval = max(WRITE_EVERY_S, 20.0 * took)
        self.next = time.monotonic() + self.interval
