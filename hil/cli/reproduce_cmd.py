"""``hil reproduce``: a document's experiment matrix on the emulated drive, beside its table."""

from __future__ import annotations

import functools
import json
import math
import time
from pathlib import Path

import click

from hil.cli.cluster_options import engine_option, scheduler_option
from hil.cli.common import friendly_errors
from hil.cli.progress import time_to_go
from hil.cli.signals import interruptible
from hil.sweep.documents import MATRICES, Matrix
from hil.sweep.matrix import Check, MatrixResult, run_matrix
from hil.sweep.point import Engine


@click.command("reproduce")
@click.argument("matrix", type=click.Choice(sorted(MATRICES)))
@click.option(
    "--out", "folder", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="folder for the recordings [default: recordings/reproduce-MATRIX-DATE-TIME]",
)  # fmt: skip
@click.option(
    "--jobs", type=click.IntRange(min=1), default=None,
    help="trials at a time: local Dask workers [default: lockstep one per pair of cores (more "
    "share the cores, slower each), direct one per core]",
)  # fmt: skip
@engine_option("lockstep")
@scheduler_option
@click.option("--force", is_flag=True, help="overwrite recordings already in the folder")
@click.option("--markdown", "as_markdown", is_flag=True, help="print the table as Markdown")
@click.option(
    "--json", "as_json", is_flag=True,
    help="print one JSON object (matrix, rows with our and the document's figures in SI, "
    "checks) on stdout, the progress on stderr",
)  # fmt: skip
@friendly_errors
@interruptible
def reproduce_command(
    matrix: str,
    folder: Path | None,
    jobs: int | None,
    engine: Engine,
    scheduler: str | None,
    force: bool,
    as_markdown: bool,
    as_json: bool,
) -> None:
    """Run MATRIX as independent trials on a Dask cluster (local by default, as many lockstep
    trials at a time as there are pairs of cores), record each, and print the results beside
    the document's values and the statements it must keep (exit status 1 if a trial failed or
    a statement does not hold, 130 / 143 if SIGINT / SIGTERM stopped it). hapticmaster: 002
    Table 7.1 (PD with none, classic, one-sided arctan, LuGre and GMS, PID with none and GMS);
    ballscrew: 000 section 4 (the sine at 1 and 5 m/min and a P2P stop, without and with the
    sinc compensator)."""
    definition = MATRICES[matrix]
    rows = definition.rows
    folder = folder or Path("recordings") / f"reproduce-{matrix}-{time.strftime('%Y%m%d-%H%M%S')}"
    say = functools.partial(click.echo, err=as_json)
    say(f"{len(rows)} trials into {folder}/")

    start = time.monotonic()
    finished: list[MatrixResult] = []

    def done(result: MatrixResult) -> None:
        finished.append(result)
        status = f"failed: {result.error}" if result.measured is None else "done"
        speed = "" if math.isnan(result.real_time_factor) else f", {result.real_time_factor:.2f}x"
        to_go = time_to_go(len(finished), len(rows), time.monotonic() - start)
        say(
            f"  {result.row.trial}: {status} ({result.wall_time_s:.1f} s{speed}); "
            f"{len(finished)}/{len(rows)} trials{to_go}"
        )

    results = run_matrix(
        rows, folder, jobs=jobs, force=force, progress=done, engine=engine, scheduler=scheduler
    )
    say(f"all trials in {time.monotonic() - start:.1f} s")
    checks = definition.checks(results)
    if as_json:
        click.echo(json.dumps(_json(definition, results, checks), indent=1))
    else:
        click.echo("")
        click.echo(definition.table(results, markdown=as_markdown))
        click.echo("")
        for check in checks:
            click.echo(f"{'holds ' if check.holds else 'FAILS '} {check.statement}")
    failed = [r for r in results if r.measured is None]
    if failed:
        raise click.ClickException(f"{len(failed)} of {len(results)} trials failed")
    broken = [c for c in checks if not c.holds]
    if broken:
        raise click.ClickException(
            f"{len(broken)} of {len(checks)} statements of the document fail"
        )


def _json(
    definition: Matrix, results: list[MatrixResult], checks: list[Check]
) -> dict[str, object]:
    """The ``--json`` object: matrix, rows (ours and the document's figures in SI under the
    same keys), checks (statement -> holds)."""
    rows = []
    for r in results:
        ours, document = definition.figures(r)
        rows.append(
            {
                "trial": r.row.trial,
                "experiment": r.row.experiment,
                "controller": r.row.feedback,
                "compensator": r.row.strategy,
                **ours,
                "error": r.error,
                "document": document,
            }
        )
    return {
        "matrix": definition.name,
        "source": definition.source,
        "rows": rows,
        "checks": {c.statement: c.holds for c in checks},
    }
