"""Run one prepared trial: emulated drive (or a real one), CiA 402 link, controller, recording.

Data flows one way: the reference and the control law make a force, the link commands it, the
drive answers with feedback; the recording taps (:class:`hil.recording.trial_taps.TrialTaps`)
record every CAN frame, every controller cycle and (emulated drive) the drive's ground truth.
The recorder never blocks the loop.

Stopping: ``stop`` (set by the CLI on Ctrl-C and SIGTERM) ends the loop at a cycle boundary,
or the start-up between two of its steps (the recording and the bus opened, the emulator
started, each drive connected, configured, enabled), and so does a trip of the controller
side's supervision (:mod:`hil.control.supervisor`: a quick stop first, the reason the result's
``aborted``); then, whatever happened, the drive gets zero torque and is disabled, the emulator
is stopped and the recording is finished (with what the run came to and how it ended, metadata
record ``"run"``: :class:`hil.recording.run_summary.RunOutcome`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from contextlib import ExitStack, suppress
from dataclasses import dataclass, field
from pathlib import Path

from hil.bus import BusConfig
from hil.link.base import DriveLink, Feedback
from hil.link.cia402 import CiA402Link
from hil.link.cyclic import CycleRecord, CycleStats, CyclicMaster, Mode, StopSignal, stop_drives
from hil.link.port import FramePort
from hil.recording import Recorder
from hil.recording.pdo_decoder import FrameDecoder, FrameDecoders
from hil.recording.run_summary import REALTIME_METADATA, RUN_METADATA, RunOutcome, trial_outcome
from hil.recording.trial_taps import TrialTaps
from hil.recording.writer import LiveSink
from hil.stop import stop_reason
from hil.trial.controller import AxesController
from hil.trial.deadlines import deadline_metadata
from hil.trial.emulator import EmulatedDriveProcess
from hil.trial.preflight import Preflight, RealtimeRefusedError, check_host
from hil.trial.prepare import PreparedTrial, prepare_trial, recording_metadata
from hil.trial.realtime_host import realtime_host
from hil.trial.spec import TrialSpec
from hil.trial.story import end_entries, host_entry, logged_warnings, preflight_entry, start_entry
from protocols.units import DriveScaling

__all__ = ["TrialResult", "execute_trial", "run_trial"]

Progress = Callable[[int, int], None]

LOCKSTEP_THREAD_BACKLOG = 2048
"""Records (about 400 cycles) a lockstep trial's recorder thread leaves queued for the waits
of the cycle loop to write: the thread's turns take the GIL from the loop at random moments,
so it writes only what the waits do not get to (and everything once they stop writing)."""

TRUTH_CLOSE_TIMEOUT = 5.0
"""[s] how long the end of a trial waits for the emulated drive to end its truth stream."""


@dataclass(frozen=True)
class TrialResult:
    """What a finished (or stopped) trial did: the recording and the cycle statistics; times
    in s."""

    output: Path
    cycles: int
    planned_cycles: int
    stopped_early: bool
    lost_feedback: int
    missed_deadlines: int
    wall_time: float
    truth_records: int
    frames_sent: int
    frames_received: int
    dropped_records: int
    truth_malformed: int = 0
    """Ground-truth records that arrived broken (not recorded)."""
    rate: float = math.nan
    """Cycle rate [Hz]."""
    aborted: str = ""
    """Why the trial ended early on its own (a limit of the controller side's supervision
    tripped, ``supervision: ...``; the drive faulted or fell silent; the emulator died), empty
    otherwise; a stop by the operator is not an abort."""
    realtime: dict[str, str] = field(default_factory=dict)
    """Realtime: what the host granted the loop and the deadline statistics (the
    ``"realtime"`` record without the pre-flight's part); empty in lockstep."""
    outcome: RunOutcome = field(kw_only=True)
    """How it ended (completed, stopped, aborted, drive fault), with why."""

    @property
    def real_time_factor(self) -> float:
        """Simulated time over the wall time of the cycle loop (NaN before a cycle ran)."""
        if not self.wall_time > 0.0:
            return math.nan
        return self.cycles / self.rate / self.wall_time

    def metadata(self) -> dict[str, str]:
        """The recording's ``"run"`` metadata record."""
        return {
            "cycles": str(self.cycles),
            "planned_cycles": str(self.planned_cycles),
            "wall_time_s": repr(self.wall_time),
            "real_time_factor": repr(self.real_time_factor),
            "lost_feedback": str(self.lost_feedback),
            "missed_deadlines": str(self.missed_deadlines),
            "truth_records": str(self.truth_records),
            "truth_malformed": str(self.truth_malformed),
            "aborted": self.aborted,
            **self.outcome.metadata(),
        }


def run_trial(
    spec: TrialSpec,
    *,
    output: Path | None = None,
    force: bool = False,
    stop: StopSignal | None = None,
    progress: Progress | None = None,
    bus_config: BusConfig | None = None,
    skip_preflight: bool = False,
) -> TrialResult:
    """Prepare and run ``spec``; returns when the trial ends or ``stop`` is set."""
    prepared = prepare_trial(spec, output=output, force=force, bus_config=bus_config)
    return execute_trial(prepared, stop=stop, progress=progress, skip_preflight=skip_preflight)


def execute_trial(
    trial: PreparedTrial,
    *,
    stop: StopSignal | None = None,
    progress: Progress | None = None,
    live: LiveSink | None = None,
    preflight: Preflight | None = None,
    skip_preflight: bool = False,
) -> TrialResult:
    """Start the emulated drive (if any), connect, enable, run the cycles and record them;
    whatever happens, the drive ends disabled and the recording finished. ``live`` gets every
    message the recorder writes (:mod:`hil.recording.live`).

    Realtime, first of all (no recording, bus or process yet): the host's pre-flight at the
    trial's rate (:func:`hil.trial.preflight.check_host`; ``preflight`` if the caller ran it),
    which raises :class:`hil.trial.preflight.RealtimeRefusedError` when the host cannot hold
    the rate; ``skip_preflight`` runs without it (logged as a warning)."""
    spec, plan = trial.spec, trial.plan
    lockstep = spec.mode is Mode.LOCKSTEP
    if not lockstep and preflight is None and not skip_preflight:
        preflight = check_host(plan.rate)
    elif not lockstep and preflight is not None and not preflight.holds:
        raise RealtimeRefusedError(preflight.line())
    plan.output.parent.mkdir(parents=True, exist_ok=True)
    attachments = [(Path(spec.source).name, spec.text.encode("utf-8"), "application/toml")]
    with Recorder(
        plan.output,
        metadata=recording_metadata(spec, plan),
        attachments=attachments,
        overwrite=trial.force,
        poll_s=0.05 if lockstep else 0.002,  # lockstep: the loop writes (see TrialTaps.idle)
        thread_backlog=LOCKSTEP_THREAD_BACKLOG if lockstep else 0,
        live=live,
    ) as recorder:
        recorder.log(start_entry(trial, "bus"))
        if not lockstep:
            recorder.log(preflight_entry(preflight))
        with logged_warnings(recorder.log):
            taps: list[TrialTaps] = []  # the run's, once it has them: how many cycles it recorded
            try:
                result = _run(trial, recorder, stop, progress, taps)
            except Exception as err:  # the recording says so too, then the caller is told
                # (any error: without a run record the file would read as a killed run's)
                ran = taps[0].cycles_recorded if taps else 0
                _finish(recorder, _failed(trial, f"{type(err).__name__}: {err}", ran))
                raise
        _finish(recorder, result)
        if not lockstep:
            checked = preflight.metadata() if preflight else {"preflight_verdict": "skipped"}
            recorder.add_metadata(REALTIME_METADATA, checked | result.realtime)
        return result


def _finish(recorder: Recorder, result: TrialResult) -> None:
    """How the trial ended, on ``/log`` and in the ``"run"`` record."""
    for entry in end_entries(result):
        recorder.log(entry)
    recorder.add_metadata(RUN_METADATA, result.metadata())


def _failed(trial: PreparedTrial, why: str, cycles: int) -> TrialResult:
    """The result of a trial that an error ended (a drive that did not answer its SDOs, ...)
    after ``cycles`` cycles (recorded)."""
    plan = trial.plan
    outcome = trial_outcome(cycles=cycles, planned_cycles=plan.cycles, aborted=why)
    return TrialResult(
        output=plan.output, cycles=cycles, planned_cycles=plan.cycles, stopped_early=True,
        lost_feedback=0, missed_deadlines=0, wall_time=0.0, truth_records=0, frames_sent=0,
        frames_received=0, dropped_records=0, rate=plan.rate, aborted=why, outcome=outcome,
    )  # fmt: skip


class _StopDuringStartError(Exception):
    """The stop was asked for during the start-up: the steps taken are undone."""


def _checkpoint(stop: StopSignal | None) -> None:
    """Between two start-up steps: a stop asked for ends the start-up here."""
    if stop is not None and stop.is_set():
        raise _StopDuringStartError


def _run(
    trial: PreparedTrial, recorder: Recorder, stop: StopSignal | None, progress: Progress | None,
    given: list[TrialTaps],
) -> TrialResult:  # fmt: skip
    """The trial's resources, opened in order and closed in the reverse order whatever
    happens: the recording's taps (closed last, so that the truth stream holds every record
    the drive sent), the bus (before the drive, so that its boot-up is on the record), the
    emulated drive, the link (zero torque and disabled first). A stop asked for during the
    start-up ends it between two steps (and none of the cycles runs). The taps are put in
    ``given`` as soon as they exist (for the caller's account of an error)."""
    spec, plan = trial.spec, trial.plan
    lockstep = spec.mode is Mode.LOCKSTEP
    problems: list[str] = []
    started = False  # the emulated drive (if any) is up: its truth stream will end
    stats = CycleStats(spec.mode, 1.0 / plan.rate)  # none ran, unless the cycles start
    faulted, fault_codes = False, tuple[int, ...]()
    realtime: dict[str, str] = {}  # realtime: what the host granted, the deadline statistics
    with ExitStack() as stack:
        stack.enter_context(suppress(_StopDuringStartError))  # left last: the rest undone
        taps = TrialTaps(recorder, deferred=lockstep, truth=trial.emulated)
        given.append(taps)
        stack.callback(lambda: taps.close(TRUTH_CLOSE_TIMEOUT if started else 0.0))
        port = FramePort(
            stack.enter_context(trial.bus.open()),
            tap=taps.tap,
            idle=taps.idle if lockstep else None,
        )
        _checkpoint(stop)
        if trial.emulated:
            overrides = spec.plant_overrides.to_json() if spec.plant_overrides else None
            emulator = EmulatedDriveProcess(
                trial.bus, spec.plant, seed=spec.seed, node_id=spec.node_id,
                truth_socket=taps.truth_socket, plant_overrides=overrides,
            )  # fmt: skip
            stack.callback(lambda: problems.extend(_exit_problems(emulator)))  # once stopped
            stack.enter_context(emulator)
        started = True
        links = [
            CiA402Link(port, a.spec.node_id, plan=trial.pdo, description=trial.description)
            for a in trial.axis_trials()
        ]
        master = CyclicMaster(port, links, period=1.0 / plan.rate, mode=spec.mode)
        connected: list[CiA402Link] = []  # the ones to stop
        stack.callback(_stop, connected, port, taps, problems)
        decoders = []
        for link in links:
            _checkpoint(stop)
            link.sync_loss_cycles = master.watchdog_cycles()
            info = link.connect()
            connected.append(link)
            scaling = DriveScaling(info.counts_per_rev, info.rated_torque, info.lead)
            mappings = link.plan.mappings(link.node_id, link.dictionary)
            decoders.append(FrameDecoder(link.node_id, mappings, scaling))
        recorder.decode_frames(decoders[0] if len(decoders) == 1 else FrameDecoders(decoders))
        for link in links:
            _checkpoint(stop)
            link.configure(1.0 / plan.rate, spec.position_limits)
        if not lockstep:  # after the emulator started (it would inherit the set-up)
            host = stack.enter_context(realtime_host(plan.rate))
            recorder.log(host_entry(host))
            realtime = host.metadata()
        for link in links:  # enabled last, one after the other: a few SDOs apart
            _checkpoint(stop)
            link.enable()
        _checkpoint(stop)
        peak_forces = [link.force_limit for link in links]
        stats = _Cycles(trial, taps, peak_forces).run(master, stop, progress)
        if not lockstep:
            realtime |= deadline_metadata(stats)
        faulted, fault_codes = _faults(links)
    outcome = trial_outcome(
        cycles=stats.cycles, planned_cycles=plan.cycles, aborted=stats.aborted,
        problems=problems, stopped=stop is not None and stop.is_set(),
        stopped_by=stop_reason(stop), fault_codes=fault_codes, faulted=faulted,
    )  # fmt: skip
    aborted = "; ".join(p for p in (stats.aborted, *problems) if p)
    return TrialResult(
        output=plan.output,
        cycles=stats.cycles,
        planned_cycles=plan.cycles,
        stopped_early=stats.cycles < plan.cycles,
        lost_feedback=stats.lost_feedback,
        missed_deadlines=stats.missed_deadlines,
        wall_time=stats.wall_time,
        truth_records=taps.truth_records,
        truth_malformed=taps.truth_malformed,
        frames_sent=port.sent,
        frames_received=port.received,
        dropped_records=recorder.stats.dropped,
        rate=plan.rate,
        aborted=aborted,
        realtime=realtime,
        outcome=outcome,
    )


def _faults(links: Sequence[DriveLink]) -> tuple[bool, tuple[int, ...]]:
    """Whether a drive is in FAULT as the cycles end, and the EMCY codes of the faults."""
    faulted = [link for link in links if link.fault() is not None]
    return bool(faulted), tuple(c for link in faulted for c in link.fault_codes() if c)


def _stop(links: list[CiA402Link], port: FramePort, taps: TrialTaps, problems: list[str]) -> None:
    """Zero torque and disable every drive, then record the frames of that."""
    problems += stop_drives(links)
    port.drain()
    taps.record_frames()


def _exit_problems(emulator: EmulatedDriveProcess) -> list[str]:
    """The emulated drive's exit, if it was not a clean one (it has been stopped)."""
    status = emulator.proc.returncode if emulator.proc is not None else None
    if status in (0, None):
        return []
    detail = emulator.errors[-1] if emulator.errors else "no message"
    return [f"emulated drive exited with status {status} ({detail})"]


class _Cycles:
    """The controller and the observer of one trial's cycle loop on the bus."""

    def __init__(self, trial: PreparedTrial, taps: TrialTaps, peak_forces: Sequence[float]) -> None:
        self.trial = trial
        self.taps = taps
        self.controller = AxesController(trial, peak_forces)

    def run(
        self, master: CyclicMaster, stop: StopSignal | None, progress: Progress | None
    ) -> CycleStats:
        cycles = self.trial.plan.cycles
        every = max(1, cycles // 200)
        records_of, record_cycle = self.controller.records, self.taps.record_cycle

        def observe(record: CycleRecord) -> None:
            for cycle in records_of(record):
                record_cycle(cycle)
            if progress is not None and (record.index % every == 0 or record.index == cycles - 1):
                progress(record.index + 1, cycles)

        stats = master.run(
            self.control, cycles, stop=stop, observer=observe,
            before_sync=self.taps.cycle_starting, supervision=self.controller,
            cycles_ended=self.taps.cycles_ended,
        )  # fmt: skip
        return stats

    def control(self, k: int, feedback: Sequence[Feedback]) -> list[float]:
        """Cycle ``k``'s force command [N at the nut] from its feedback."""
        if all(fb.fresh for fb in feedback):
            self.taps.feedback_arrived()
        return self.controller.control(k, feedback)
