"""``hil identify EXPERIMENT``: run an identification experiment on the bench (or fit an
existing recording or CSV), print the identified parameters with their confidence intervals
and residuals, write them as a compensator-parameter file and draw the pictures."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from hil.cli.bus_options import BusOptions, bus_options
from hil.cli.common import friendly_errors
from hil.cli.signals import OperatorStop, operator_stop, stop_status
from hil.cli.trial_options import PresetName
from kernel.errors import BenchError

if TYPE_CHECKING:
    from hil.identify.experiments import Identified, Setup

EXPERIMENTS = ("friction-map", "breakaway", "hysteresis", "frf", "rigid-body")


def _floats(text: str | None, option: str) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError as err:
        raise click.BadParameter(
            f"comma-separated numbers, got {text!r}", param_hint=option
        ) from err


@click.command("identify")
@click.argument("experiment", type=click.Choice(EXPERIMENTS))
@click.option("--trial", "trial", default=None,
              help="a trial (shipped name or .toml) whose plant, bus, controller, seed and "
              "plant overrides the experiment uses")  # fmt: skip
@click.option(
    "--plant", type=PresetName(), default=None,
    help="plant preset (emulated drive) [default: hapticmaster-z]",
)  # fmt: skip
@click.option("--plant-overrides", "overrides", default=None, metavar="JSON",
              help="changes to the emulated plant, as for hil drive (unseen by the fit)",
              )  # fmt: skip
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=None)
@click.option("--engine", type=click.Choice(["bus", "direct"]), default="bus", show_default=True,
              help="as hil run: bus (emulated drive process over CAN) or direct (one "
              "process)")  # fmt: skip
@click.option("--real-drive", is_flag=True, help="reach an existing drive through the bus options")
@click.option("--record", "record", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="the recording [default: recordings/identify-EXPERIMENT-DATE.mcap]")  # fmt: skip
@click.option("--overwrite", is_flag=True,
              help="replace an existing recording, or a --out file that is not a parameter "
              "file of this plant")  # fmt: skip
@click.option("--from", "source", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None,
              help="fit an existing recording (.mcap) or, for rigid-body, a CSV")  # fmt: skip
@click.option("--time", "time_column", default=None, help="CSV column of the time [s]")
@click.option("--position", "position_column", default=None, help="CSV column of the position [m]")
@click.option("--force", "force_column", default=None, help="CSV column of the force [N]")
@click.option("--velocities", default=None, metavar="V1,V2,...",
              help="friction-map velocities [m/s] (default 12 log-spaced, 1e-4..0.2)")  # fmt: skip
@click.option(
    "--positions",
    default=None,
    metavar="X1,X2,...",
    help="break-away positions [m]; hysteresis: its loop's rest (one, default 0)",
)
@click.option("--level", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="break-away ramps' top force [N] (default 60)")  # fmt: skip
@click.option(
    "--wipe",
    "wipe_cycles",
    type=click.IntRange(min=0),
    default=None,
    help="hysteresis: cycles (0.25 s each) of a decaying force that first wipe out "
    "the friction's memory, for an axis not at rest in a virgin state (default 0)",
)
@click.option("--amplitude", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="hysteresis force amplitude (default 0.9 x the lower break-away force "
              "measured at the loop's rest first) or the FRF chirp's (20 N)")  # fmt: skip
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="write the identified parameters (compensator-parameter format; merged "
              "into an existing file of the same plant)")  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="print the result as JSON")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="draw the pictures into this folder")  # fmt: skip
@click.option(
    "--format", "fmt", type=click.Choice(["png", "svg"]), default="png", show_default=True
)
@bus_options
@friendly_errors
def identify_command(
    experiment: str, trial: str | None, plant: str | None, overrides: str | None,
    seed: int | None, engine: str, real_drive: bool, record: Path | None, overwrite: bool,
    source: Path | None, time_column: str | None, position_column: str | None,
    force_column: str | None, velocities: str | None, positions: str | None,
    level: float | None, wipe_cycles: int | None, amplitude: float | None, out: Path | None,
    as_json: bool, plot_dir: Path | None, fmt: str, bus: BusOptions,
) -> None:  # fmt: skip
    """Identify EXPERIMENT (friction-map, breakaway, hysteresis, frf, rigid-body) on the
    emulated drive (default), a real one (--real-drive and the bus options), or from a
    recording or CSV (--from). SIGINT / SIGTERM stop the trial running (exit status 130 /
    143); a trial that does not complete is an error (exit status 1)."""
    if out is not None and experiment in ("breakaway", "rigid-body"):
        raise click.BadParameter(
            f"{experiment} identifies no compensator parameter (the file format has none)",
            param_hint="--out",
        )
    if out is not None and out.suffix.lower() != ".toml":
        raise click.BadParameter(
            f"a .toml file (compensator parameters), got {str(out)!r}", param_hint="--out"
        )  # so that --overwrite never puts parameters over a recording or a CSV
    columns = (time_column, position_column, force_column)
    if source is not None and source.suffix.lower() == ".csv":
        result = _from_csv(experiment, source, columns, plant)
    elif any(c is not None for c in columns):
        raise click.BadParameter(
            "only with --from FILE.csv", param_hint="--time/--position/--force"
        )
    elif source is not None:
        from hil.identify.experiments import fit_record, read_record

        record_ = read_record(source)
        result = fit_record(experiment, record_, plant or record_.plant or "unknown")
    else:
        setup = _setup(trial, plant, overrides, seed, velocities, positions, level, amplitude,
                       wipe_cycles)  # fmt: skip
        if out is not None:  # a refused --out said before the trials, not after them
            from hil.identify.params_file import check_target

            check_target(out, setup.plant, overwrite=overwrite)
        stop = operator_stop(click.get_current_context())  # before a trial starts
        try:
            result = _run(experiment, setup, engine, real_drive, record, overwrite, bus, stop)
        except BenchError as err:
            if not stop.flag.is_set():
                raise
            click.echo(f"Error: {err}", err=True)  # stopped by the operator: the signal's status
            raise SystemExit(stop_status(stop.flag.reason)) from err
        stop.release()
    _report(result, as_json)
    if out is not None:
        from hil.identify.params_file import write_parameters

        action = write_parameters(out, result.plant, result.sections, overwrite=overwrite)
        if not as_json:
            click.echo(f"{action} {out}")
    if plot_dir is not None and result.plot is not None:
        for path in result.plot(plot_dir, fmt):
            if not as_json:
                click.echo(f"wrote {path}")


def _setup(
    trial: str | None, plant: str | None, overrides: str | None, seed: int | None,
    velocities: str | None, positions: str | None, level: float | None, amplitude: float | None,
    wipe_cycles: int | None = None,
) -> Setup:  # fmt: skip
    from hil.identify.experiments import DEFAULT_PLANT, Setup
    from hil.trial.spec import load_trial

    base = load_trial(trial) if trial is not None else None
    if base is not None and plant is not None:
        base = base.with_overrides(plant=plant)
    parsed: dict[str, Any] | None = None
    if overrides is not None:
        try:
            parsed = json.loads(overrides)
        except json.JSONDecodeError as err:
            raise click.BadParameter(
                f"a JSON object ({err})", param_hint="--plant-overrides"
            ) from err
        if not isinstance(parsed, dict):
            raise click.BadParameter("a JSON object", param_hint="--plant-overrides")
    options = {"velocities": _floats(velocities, "--velocities"),
               "positions": _floats(positions, "--positions"), "level": level,
               "amplitude": amplitude, "wipe_cycles": wipe_cycles}  # fmt: skip
    return Setup(
        plant=plant or (base.plant if base is not None else DEFAULT_PLANT), base=base,
        seed=seed if seed is not None else (base.seed if base is not None else 1),
        overrides=parsed, options=options,
    )  # fmt: skip


def _run(
    experiment: str, setup: Setup, engine: str, real_drive: bool, record: Path | None,
    overwrite: bool, bus: BusOptions, stop: OperatorStop,
) -> Identified:  # fmt: skip
    from dataclasses import replace

    from hil.bus import BusConfig
    from hil.identify.experiments import identify
    from hil.trial.spec import BusSpec

    if engine == "direct" and real_drive:
        raise click.BadParameter(
            "direct steps an emulated drive (not --real-drive)", param_hint="--engine"
        )
    config: BusConfig | None = None
    if real_drive:
        config = bus.resolve()
        base = setup.base
        spec_bus = BusSpec(config.interface, config.channel, config.bitrate, config.port)
        if base is None:
            raise click.BadParameter(
                "a trial file (--trial) with the drive's rate and controller",
                param_hint="--real-drive",
            )
        setup = replace(setup, base=replace(base, bus=spec_bus))
    elif bus.explicit:
        config = bus.resolve()
    return identify(experiment, setup, engine=engine, output=record, overwrite=overwrite,
                    bus_config=config, stop=stop.flag)  # fmt: skip


def _from_csv(
    experiment: str, source: Path, columns: tuple[str | None, ...], plant: str | None
) -> Identified:
    if experiment != "rigid-body":
        raise click.BadParameter(
            f"a CSV is read by rigid-body only, not {experiment}", param_hint="--from"
        )
    time, position, force = columns
    if time is None or position is None or force is None:
        raise click.BadParameter(
            "a CSV needs --time, --position and --force (column names)", param_hint="--from"
        )
    from hil.identify.experiments import fit_rigid_body_arrays
    from hil.identify.rigid_body_fit import read_record_csv

    t, x, f = read_record_csv(source, time=time, position=position, force=force)
    return fit_rigid_body_arrays(t, x, f, plant or "unknown", source)


def _clean(value: float) -> float | None:
    return float(f"{value:.6g}") if math.isfinite(value) else None


def _report(result: Identified, as_json: bool) -> None:
    if as_json:
        click.echo(json.dumps({
            "experiment": result.experiment, "plant": result.plant,
            "values": {g: {k: _clean(v) for k, v in d.items()} for g, d in result.values.items()},
            "intervals_95": {g: {k: _clean(v) for k, v in d.items()}
                             for g, d in result.intervals.items()},
            "residuals": {k: _clean(v) for k, v in result.residuals.items()},
            "recordings": [str(p) for p in result.recordings], "notes": result.notes,
        }, indent=2))  # fmt: skip
        return
    click.echo(f"{result.experiment} on {result.plant} ({', '.join(map(str, result.recordings))})")
    for group, values in result.values.items():
        click.echo(f"  {group}:")
        for name, value in values.items():
            half = result.intervals.get(group, {}).get(name, math.nan)
            ci = f" ± {half:.3g}" if math.isfinite(half) else ""
            click.echo(f"    {name} = {value:.6g}{ci}")
    for name, value in result.residuals.items():
        click.echo(f"  residual {name} = {value:.4g}")
    for note in result.notes:
        click.echo(f"  note: {note}")
