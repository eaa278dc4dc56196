"""``hil run``: run a trial on the emulated drive (default) or a real one, record it to MCAP.

The trial file, the overrides and the plant are checked before anything heavy is loaded (the
controllers, the recorder, the bus), so that a bad input is reported at once. SIGINT and SIGTERM
stop the trial from the command's first line on (:func:`hil.cli.signals.operator_stop`); the
exit status follows how the trial ended (:func:`hil.cli.signals.exit_status`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import click

from hil.cli.bus_options import BusOptions, bus_options
from hil.cli.common import friendly_errors
from hil.cli.progress import ProgressLine
from hil.cli.signals import EXIT_FAILED, OperatorStop, exit_status, operator_stop
from hil.cli.trial_options import kind_options, options_used, with_options
from hil.link.mode import Mode
from hil.trial.spec import DEFAULT_TRIAL, BusSpec, DobSpec, TrialSpec, load_trial
from kernel.errors import ConfigError

if TYPE_CHECKING:
    from hil.bus import BusConfig
    from hil.recording.writer import LiveSink
    from hil.trial.preflight import Preflight
    from hil.trial.prepare import PreparedTrial
    from hil.trial.runner import TrialResult


@click.command("run")
@click.argument("trial", required=False, default=DEFAULT_TRIAL)
@kind_options
@click.option(
    "--parameters", "parameters", type=click.Path(dir_okay=False, path_type=Path), default=None,
    metavar="FILE", help="the compensator's parameters from this file (the format of "
    "hil/compensation/presets, as hil identify --out writes it) instead of the shipped ones",
)  # fmt: skip
@click.option(
    "--dob", "dob_bandwidth", type=click.FloatRange(min=0.0), default=None, metavar="HZ",
    help="disturbance observer (000) with this low-pass bandwidth in Hz, 0 for none",
)  # fmt: skip
@click.option("--mode", type=click.Choice([m.value for m in Mode]), default=None)
@click.option(
    "--engine", type=click.Choice(["bus", "direct"]), default="bus", show_default=True,
    help="bus: controller and emulated drive in two processes over CAN; direct: the same "
    "controller, drive and plant stepped in this process without a bus (lockstep results, "
    "bit for bit, several times faster; no CAN frames recorded)",
)  # fmt: skip
@click.option("--rate", type=click.FloatRange(min=1.0, max=100_000.0), default=None, help="Hz")
@click.option("--duration", type=click.FloatRange(min=0.0, min_open=True), default=None, help="s")
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), default=None)
@click.option("--out", "output", type=click.Path(dir_okay=False, path_type=Path), default=None)
@click.option("--force", is_flag=True, help="overwrite an existing recording")
@click.option(
    "--spin-window", type=click.FloatRange(min=0.0), default=None, metavar="SECONDS",
    help="udp_loopback: poll this long after a frame instead of sleeping (default 0.002; "
    "0 when trials share the cores)",
)  # fmt: skip
@click.option(
    "--real-drive", is_flag=True,
    help="reach an existing drive through the bus options instead of starting an emulated one",
)  # fmt: skip
@click.option(
    "--drive", "drive", type=click.Path(exists=True, dir_okay=False, path_type=Path),
    default=None, metavar="FILE",
    help="a real drive's description (its EDS, node id, units, limits; docs/real-drives.md), "
    "reached through the bus options like --real-drive",
)  # fmt: skip
@click.option(
    "--live", is_flag=True,
    help="serve the recording's topics live over the Foxglove WebSocket protocol while the "
    "trial runs (bus engine; needs the extra 'live')",
)  # fmt: skip
@click.option(
    "--live-port", type=click.IntRange(0, 65535), default=8765, show_default=True,
    help="port of --live (0: any free one)",
)  # fmt: skip
@click.option(
    "--skip-realtime-preflight", "skip_preflight", is_flag=True,
    help="expert: run a realtime trial without first measuring whether this host wakes the "
    "cycle loop on time at its rate (a warning in the log and here)",
)  # fmt: skip
@click.option(
    "--preflight-seconds", type=click.FloatRange(min=0.01, max=60.0), default=1.0,
    show_default=True, metavar="SECONDS",
    help="how long the realtime pre-flight measures the host at the trial's rate",
)  # fmt: skip
@bus_options
@friendly_errors
def run_command(
    trial: str,
    plant: str | None,
    controller_kind: str | None,
    reference_kind: str | None,
    compensator_kind: str | None,
    parameters: Path | None,
    dob_bandwidth: float | None,
    mode: str | None,
    engine: str,
    rate: float | None,
    duration: float | None,
    seed: int | None,
    output: Path | None,
    force: bool,
    spin_window: float | None,
    real_drive: bool,
    drive: Path | None,
    live: bool,
    live_port: int,
    skip_preflight: bool,
    preflight_seconds: float,
    bus: BusOptions,
) -> None:
    """Run TRIAL (a shipped trial name or a .toml file; default: the HapticMaster reversal
    with GMS feedforward) and record it; prints a summary of the recording. Exit status 0 for
    a completed trial, 130 / 143 when SIGINT / SIGTERM stopped it, 1 for an abort or a fault."""
    stop = operator_stop(click.get_current_context())  # first: no signal from here on is lost
    base = load_trial(trial)
    spec = base.with_overrides(
        plant=plant,
        controller_kind=controller_kind,
        compensator_kind=compensator_kind,
        reference_kind=reference_kind,
        mode=Mode(mode) if mode else None,
        rate=rate,
        duration=duration,
        seed=seed,
    )
    # another kind than the file's: the file's table was written for its own kind
    if compensator_kind is not None and compensator_kind != base.compensator_kind:
        spec = spec.with_overrides(compensator={})  # the plant's identified parameters
    if controller_kind is not None and controller_kind != base.controller_kind:
        spec = replace(spec, controller={})
    if reference_kind is not None and reference_kind != base.reference_kind:
        spec = replace(spec, reference={})
    if parameters is not None:
        spec = replace(spec, compensator={}, compensator_parameters=parameters)
    if dob_bandwidth is not None:
        dob = replace(spec.dob or DobSpec(dob_bandwidth), bandwidth=dob_bandwidth)
        spec = replace(spec, dob=dob if dob_bandwidth > 0.0 else None)
    if drive is not None:
        real_drive = True
        spec = replace(spec, drive=drive)
    if engine == "direct" and (real_drive or spec.mode is not Mode.LOCKSTEP):
        raise click.BadParameter(
            f"direct steps an emulated drive in lockstep (not with --real-drive or mode "
            f"{spec.mode.value!r})",
            param_hint="--engine",
        )
    if live and engine == "direct":
        raise click.BadParameter(
            "the direct engine writes its recording after the run; use --engine bus",
            param_hint="--live",
        )
    if real_drive:
        config = _bus(bus, real_drive, spin_window)
        spec = spec.with_overrides(
            bus=BusSpec(config.interface, config.channel, config.bitrate, config.port)
        )
    _check(spec)
    if not real_drive:
        config = _bus(bus, real_drive, spin_window)
    from hil.trial.prepare import prepare_trial  # the controllers, the link, the recorder

    prepared = prepare_trial(spec, output=output, force=force, bus_config=config)
    # before any process, bus or recording
    preflight = _preflight(prepared, skip_preflight, preflight_seconds)
    if live:
        from hil.recording.live import FOXGLOVE_LAYOUT, LiveServer

        with LiveServer(live_port) as server:
            click.echo(
                f"live view: {server.url} (Foxglove: Open connection; layout {FOXGLOVE_LAYOUT})"
            )
            result = _execute(prepared, spec, stop, direct=False, live=server, preflight=preflight)
    else:
        result = _execute(prepared, spec, stop, direct=engine == "direct", preflight=preflight)
    _summary(prepared, result)


_OVERRIDES = {
    "plant": "--plant", "controller_kind": "--controller", "reference_kind": "--reference",
    "compensator_kind": "--compensator", "dob_bandwidth": "--dob", "mode": "--mode",
    "rate": "--rate", "duration": "--duration", "seed": "--seed",
}  # fmt: skip
"""Parameters of ``hil run`` that change the trial -> their option."""


def _check(spec: TrialSpec) -> None:
    """Build the trial's parts and drop them before anything starts (:func:`hil.trial.check.
    check_trial`); an error the options made says so (``trial.toml with --rate 3: ...``)."""
    from hil.trial.check import check_trial

    try:
        check_trial(spec)
    except ConfigError as err:
        used = options_used(click.get_current_context(), _OVERRIDES)
        raise with_options(err, spec.source, used) from err


def _bus(options: BusOptions, real_drive: bool, spin_window: float | None) -> BusConfig:
    """The drive (real, or emulated on a bus asked for) is reached on the bus options' bus;
    otherwise the emulated drive gets a port of its own, with the keyword arguments that the
    python-can configuration gives the bench's interface (``wire_time``, ``spin_window``)."""
    from hil.bus import BusConfig

    asked = options.resolve()
    if real_drive or options.explicit:
        config = asked
    else:
        config = BusConfig.for_trial(asked.bitrate)
        if asked.interface == config.interface:
            config = config.with_extra(**asked.extra)
    return config if spin_window is None else config.with_extra(spin_window=spin_window)


def _preflight(prepared: PreparedTrial, skip: bool, seconds: float) -> Preflight | None:
    """Realtime: the host's pre-flight at the trial's rate, its line shown (a refusal is the
    error, exit status 1); skipped, the warning. None in lockstep or skipped."""
    if prepared.spec.mode is not Mode.REALTIME:
        return None
    from hil.trial.story import PREFLIGHT_SKIPPED

    if skip:
        click.echo(f"Warning: {PREFLIGHT_SKIPPED}", err=True)
        return None
    from hil.trial.preflight import check_host

    preflight = check_host(prepared.plan.rate, seconds)
    click.echo(preflight.line())
    return preflight


def _execute(
    prepared: PreparedTrial,
    spec: TrialSpec,
    stop: OperatorStop,
    *,
    direct: bool,
    live: LiveSink | None = None,
    preflight: Preflight | None = None,
) -> TrialResult:
    """Run the trial with a progress line; ``stop`` (Ctrl-C, SIGTERM) ends it at a cycle
    boundary or between two steps of its start-up, and is released once the recording is
    finished."""
    from hil.trial.direct import run_direct
    from hil.trial.runner import execute_trial

    line = ProgressLine(spec.name, prepared.plan.cycles, "cycles")
    flag = stop.flag
    try:
        if direct:
            return run_direct(prepared, record=True, stop=flag, progress=line.update).result
        return execute_trial(
            prepared, stop=flag, progress=line.update, live=live, preflight=preflight,
            skip_preflight=preflight is None,
        )  # fmt: skip
    finally:  # also when the trial fails: the line is ended before the error is shown
        line.finish(always=True)
        stop.release()


def _summary(prepared: PreparedTrial, result: TrialResult) -> None:
    """What was recorded, how fast the cycles ran, the analysis (with how the trial ended);
    then the exit status of the outcome: an abort or a fault is an error, a stop by the
    operator 128 + its signal's number."""
    from hil.analysis.report import analyze, format_report
    from hil.recording.reader import read_recording
    from hil.recording.run_summary import OutcomeKind

    click.echo(f"recorded {result.output}")
    if result.wall_time > 0.0:
        click.echo(
            f"ran {result.cycles} cycles in {result.wall_time:.2f} s "
            f"({result.real_time_factor:.2f}x real time)"
        )
    report = analyze(read_recording(result.output), bitrate=prepared.bus.bitrate)
    click.echo(format_report(report))
    outcome = result.outcome
    status = exit_status(outcome)
    if outcome.kind is OutcomeKind.FAULT:
        raise click.ClickException(f"trial ended: {outcome.describe()}")
    if status == EXIT_FAILED:
        raise click.ClickException(f"trial aborted: {outcome.reason or outcome.describe()}")
    if status:
        click.echo(f"trial {outcome.describe()}", err=True)
        raise SystemExit(status)
