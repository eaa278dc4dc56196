"""Run one trial: emulated drive (or a real one), CiA 402 link, controller, recording.

Data flows one way: the reference and the controller make a force, the link turns it into a
torque command, the drive answers with feedback; a tap on the link records every CAN frame,
the cycle observer records every controller cycle, and (emulated drive) a stream from the
drive process records its ground truth. The recorder never blocks the loop.

Stopping: ``stop`` (set by the CLI on Ctrl-C and SIGTERM) ends the loop at a cycle boundary;
then, whatever happened, the drive gets zero torque and is disabled, the emulator is stopped
and the recording is finished.
"""

from __future__ import annotations

import json
import math
import platform
import socket
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import can

import hil
from hil.bus import BusConfig
from hil.compensation import Compensator, build_compensator
from hil.compensation.presets import identified_parameters, preset_source
from hil.control.dob import DisturbanceObserver
from hil.control.factory import build_controller
from hil.control.law import ControlLaw, ControlTerms
from hil.link.base import Feedback
from hil.link.cia402 import CiA402Link
from hil.link.cyclic import (
    CycleRecord,
    CycleStats,
    CyclicMaster,
    Mode,
    StopSignal,
    stop_drives,
)
from hil.link.pdo_plan import PLANS, PdoPlan, check_plans
from hil.link.port import FramePort
from hil.recording import (
    CYCLE_TOPIC,
    FRAMES_TOPIC,
    TRUTH_TOPIC,
    ControllerCycle,
    Direction,
    DriveTruth,
    Recorder,
    frame_from_message,
)
from hil.recording.errors import RecordingExistsError
from hil.reference.base import Reference
from hil.reference.factory import build_reference
from hil.trial.emulator import EmulatedDriveProcess
from hil.trial.quiet_window import QuietWindow
from hil.trial.spec import DobSpec, TrialSpec
from hil.trial.truth_receiver import TruthReceiver
from kernel.errors import ConfigError

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class TrialPlan:
    """What a trial resolves to before anything starts: rate [Hz], cycles, output file."""

    rate: float
    cycles: int
    output: Path


@dataclass(frozen=True)
class TrialResult:
    """What a finished (or stopped) trial did: the recording and the cycle statistics."""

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
    aborted: str = ""
    """Why the trial ended early on its own (the drive faulted or fell silent; the emulator
    died), empty otherwise; a stop by the operator is not an abort."""


LOCKSTEP_THREAD_BACKLOG = 2048
"""Records (about 400 cycles) a lockstep trial's recorder thread leaves queued for the waits
of the cycle loop to write: the thread's turns take the GIL from the loop at random moments,
so it writes only what the waits do not get to (and everything once they stop writing)."""


def default_output(spec: TrialSpec, folder: Path = Path("recordings")) -> Path:
    """``recordings/NAME-YYYYmmdd-HHMMSS.mcap``."""
    return folder / f"{spec.name}-{time.strftime('%Y%m%d-%H%M%S')}.mcap"


def _plant_rate(spec: TrialSpec) -> float:
    if spec.rate is not None:
        return spec.rate
    if spec.bus is not None:
        raise ConfigError(spec.source, "rate", "a cycle rate in Hz for a drive on a given bus")
    from drive_emulator.presets import load_preset  # the emulated plant's own rate

    return load_preset(spec.plant).axis(spec.axis).cycle_rate


def plan_trial(spec: TrialSpec, reference: Reference, output: Path | None) -> TrialPlan:
    rate = _plant_rate(spec)
    duration = spec.duration if spec.duration is not None else reference.duration
    cycles = max(1, round(duration * rate))
    return TrialPlan(rate, cycles, output or spec.output or default_output(spec))


def _metadata(spec: TrialSpec, plan: TrialPlan) -> dict[str, dict[str, str]]:
    resolved = asdict(spec)
    resolved.pop("text")
    trial = {
        "name": spec.name,
        "source": spec.source,
        "resolved": json.dumps(resolved, default=str, sort_keys=True),
        "rate_hz": repr(plan.rate),
        "cycles": str(plan.cycles),
        "mode": spec.mode.value,
        "seed": str(spec.seed),
        "pdo": spec.pdo,
    }
    plant = {"preset": spec.plant, "axis": spec.axis or ""}
    if spec.bus is None:
        from drive_emulator.presets import preset_path

        plant["preset_toml"] = preset_path(spec.plant).read_text(encoding="utf-8")
    return {
        "trial": trial,
        "plant": plant,
        "software": {
            "hil": hil.__version__,
            "python": sys.version.split()[0],
            "python-can": can.__version__,
        },
        "host": {"name": socket.gethostname(), "platform": platform.platform()},
    }


@dataclass(frozen=True)
class PreparedTrial:
    """A trial checked and built, nothing started yet: every bad input fails before this."""

    spec: TrialSpec
    plan: TrialPlan
    reference: Reference
    law: ControlLaw
    pdo: PdoPlan
    bus: BusConfig
    emulated: bool
    force: bool


def _compensator(spec: TrialSpec, h: float) -> tuple[Compensator | None, TrialSpec]:
    """The trial's compensator, and the trial with the parameters it got: a ``[compensator]``
    table with only the kind takes those identified for the plant (``hil/compensation/
    presets``; errors then name that file), and the recording says which they were."""
    if spec.compensator:
        params, source = dict(spec.compensator), spec.source
    else:
        params = identified_parameters(spec.plant, spec.compensator_kind, spec.source)
        source = preset_source(spec.plant) if params else spec.source
    compensator = build_compensator(spec.compensator_kind, params, source, h)
    return compensator, replace(spec, compensator=params)


def _observer(spec: TrialSpec, dob: DobSpec, h: float) -> DisturbanceObserver:
    mass = dob.mass if dob.mass is not None else spec.feedforward_mass
    if not mass > 0.0:
        raise ConfigError(
            spec.source, "dob.mass", "the nominal mass in kg (no [feedforward] mass to take)"
        )
    try:
        return DisturbanceObserver(dob.bandwidth, h, mass, dob.viscous, dob.limit)
    except ConfigError as err:
        raise ConfigError(spec.source, f"dob.{err.key}", err.expected) from err


def prepare_trial(
    spec: TrialSpec,
    *,
    output: Path | None = None,
    force: bool = False,
    bus_config: BusConfig | None = None,
) -> PreparedTrial:
    """Check and build everything a trial needs (reference, controller, compensator, bus, bus
    load, output file) without starting anything.

    The drive is emulated unless the trial has a ``[bus]`` table (or ``--real-drive`` gave it
    one); ``bus_config`` is the bus to use, by default a fresh port for an emulated drive and
    the ``[bus]`` table resolved the python-can way for a real one."""
    base_dir = Path(spec.source).parent if spec.source.endswith(".toml") else None
    reference = build_reference(spec.reference_kind, spec.reference, spec.source, base_dir)
    plan = plan_trial(spec, reference, output)
    if plan.output.exists() and not force:
        raise RecordingExistsError(plan.output, "exists; use --force to overwrite it")
    h = 1.0 / plan.rate
    controller = build_controller(spec.controller_kind, spec.controller, h, spec.source)
    compensator, spec = _compensator(spec, h)
    law = ControlLaw(
        controller,
        h,
        use_velocity_error=controller.uses_velocity_error,
        mass=spec.feedforward_mass,
        compensator=compensator,
        extra_terms=[] if spec.dob is None else [_observer(spec, spec.dob, h)],
    )
    pdo = PLANS[spec.pdo]
    emulated = spec.bus is None
    if bus_config is not None:
        config = bus_config
    elif spec.bus is None:
        config = BusConfig.for_trial()
    else:
        b = spec.bus
        config = BusConfig.resolve(b.interface, b.channel, b.bitrate, port=b.port)
    check_plans([pdo], plan.rate, config.bitrate, source=spec.source)
    return PreparedTrial(spec, plan, reference, law, pdo, config, emulated, force)


def run_trial(
    spec: TrialSpec,
    *,
    output: Path | None = None,
    force: bool = False,
    stop: StopSignal | None = None,
    progress: Progress | None = None,
    bus_config: BusConfig | None = None,
) -> TrialResult:
    """Prepare and run ``spec``; returns when the trial ends or ``stop`` is set."""
    prepared = prepare_trial(spec, output=output, force=force, bus_config=bus_config)
    return execute_trial(prepared, stop=stop, progress=progress)


def execute_trial(
    trial: PreparedTrial, *, stop: StopSignal | None = None, progress: Progress | None = None
) -> TrialResult:
    """Start the emulated drive (if any), connect, enable, run the cycles and record them;
    whatever happens, the drive ends disabled and the recording finished."""
    spec, plan = trial.spec, trial.plan
    plan.output.parent.mkdir(parents=True, exist_ok=True)
    attachments = [(Path(spec.source).name, spec.text.encode("utf-8"), "application/toml")]
    with Recorder(
        plan.output,
        metadata=_metadata(spec, plan),
        attachments=attachments,
        overwrite=trial.force,
        poll_s=0.05 if spec.mode is Mode.LOCKSTEP else 0.002,  # lockstep: see write_some
        thread_backlog=LOCKSTEP_THREAD_BACKLOG if spec.mode is Mode.LOCKSTEP else 0,
    ) as recorder:
        return _Session(trial, recorder).run(stop, progress)


class _Session:
    """One run of a prepared trial with its recorder: the taps and the loop."""

    def __init__(self, trial: PreparedTrial, recorder: Recorder) -> None:
        self.trial = trial
        self.recorder = recorder
        self.cycle = -1  # the cycle frames belong to (-1: set-up, outside the cycles)
        self.frames: deque[tuple[can.Message, bool, int]] = deque()  # tapped, not recorded
        self.defer_frames = trial.spec.mode is Mode.LOCKSTEP  # recorded in the wait
        self.receiver: TruthReceiver | None = None
        self.quiet = QuietWindow()

    def on_truth(self, record: DriveTruth) -> None:
        self.recorder.record(TRUTH_TOPIC, time.time_ns(), record)

    def write_while_waiting(self) -> bool:
        """Idle work of a lockstep wait. In its quiet part (:class:`QuietWindow`: the drive
        cannot have answered yet) as much as there is; after that one piece a call, since an
        answer that arrives waits for the piece in hand."""
        if not self.quiet.quiet():
            return self._record_one()
        worked = False
        while self._record_one():
            worked = True
            if not self.quiet.quiet():
                break
        return worked

    def _record_one(self) -> bool:
        """One piece of recording work, a few microseconds: a tapped frame, else a truth
        record, else a record written to the file; False if there was none."""
        if self.frames:
            self.record_frame()
            return True
        if self.receiver is not None and self.receiver.pump(1):
            return True
        return self.recorder.write_some(1) > 0

    def tap(self, msg: can.Message, sent: bool) -> None:
        """Every frame: kept (cheaply) to be recorded while waiting, or recorded now."""
        self.frames.append((msg, sent, self.cycle))
        if not self.defer_frames:
            self.record_frames()

    def record_frames(self) -> None:
        """Record every tapped frame."""
        frames, self.frames = self.frames, deque()
        for frame in frames:
            self._record(*frame)

    def record_frame(self) -> None:
        """Record the oldest tapped frame."""
        self._record(*self.frames.popleft())

    def _record(self, msg: can.Message, sent: bool, cycle: int) -> None:
        direction = Direction.TX if sent else Direction.RX
        log_time, record = frame_from_message(msg, direction, cycle if cycle >= 0 else None)
        self.recorder.record(FRAMES_TOPIC, log_time, record)

    def run(self, stop: StopSignal | None, progress: Progress | None) -> TrialResult:
        trial, spec, plan = self.trial, self.trial.spec, self.trial.plan
        receiver = (
            TruthReceiver(self.on_truth, deferred=self.defer_frames) if trial.emulated else None
        )
        self.receiver = receiver
        emulator = None
        if trial.emulated:
            assert receiver is not None
            emulator = EmulatedDriveProcess(
                trial.bus, spec.plant, seed=spec.seed, node_id=spec.node_id,
                truth_socket=receiver.path,
            )  # fmt: skip
        stats = CycleStats(spec.mode, 1.0 / plan.rate)
        sent = received = 0
        problems: list[str] = []
        started = False
        try:
            if emulator is not None:
                emulator.__enter__()
            started = True
            with trial.bus.open() as bus:
                # in lockstep the wait for feedback writes the recording, so that the writer
                # thread seldom takes the GIL from the loop
                idle = self.write_while_waiting if spec.mode is Mode.LOCKSTEP else None
                port = FramePort(bus, tap=self.tap, idle=idle)
                link = CiA402Link(port, spec.node_id, plan=trial.pdo)
                master = CyclicMaster(port, [link], period=1.0 / plan.rate, mode=spec.mode)
                link.sync_loss_cycles = master.watchdog_cycles()
                try:
                    info = link.connect()
                    link.configure(1.0 / plan.rate, spec.position_limits)
                    link.enable()
                    stats = self._cycles(master, info.lead, stop, progress)
                finally:
                    problems += stop_drives([link])
                    port.drain()
                    self.record_frames()
                    sent, received = port.sent, port.received
        finally:
            if emulator is not None:
                status = emulator.stop()
                if started and status not in (0, None):
                    detail = emulator.errors[-1] if emulator.errors else "no message"
                    problems.append(f"emulated drive exited with status {status} ({detail})")
            if receiver is not None:
                receiver.close(timeout=5.0 if started else 0.0)
        aborted = "; ".join(p for p in (stats.aborted, *problems) if p)
        return TrialResult(
            output=plan.output,
            cycles=stats.cycles,
            planned_cycles=plan.cycles,
            stopped_early=stats.cycles < plan.cycles,
            lost_feedback=stats.lost_feedback,
            missed_deadlines=stats.missed_deadlines,
            wall_time=stats.wall_time,
            truth_records=receiver.records if receiver is not None else 0,
            frames_sent=sent,
            frames_received=received,
            dropped_records=self.recorder.stats.dropped,
            aborted=aborted,
        )

    def _cycles(
        self,
        master: CyclicMaster,
        lead: float,
        stop: StopSignal | None,
        progress: Progress | None,
    ) -> CycleStats:
        plan, law, reference, recorder = (
            self.trial.plan, self.trial.law, self.trial.reference, self.recorder
        )  # fmt: skip
        h = 1.0 / plan.rate
        newton_metres_per_newton = lead / (2.0 * math.pi)
        terms: list[ControlTerms | None] = [None]
        refs = [reference.sample(0.0)]
        every = max(1, plan.cycles // 200)

        quiet = self.quiet

        def controller(k: int, feedback: Sequence[Feedback]) -> list[float]:
            fb = feedback[0]
            if fb.fresh:
                quiet.feedback_arrived()
            ref = reference.sample(k * h)
            out = law.step(ref, fb.position, fb.velocity)
            terms[0] = out
            refs[0] = ref
            return [out.total * newton_metres_per_newton]

        def observe(record: CycleRecord) -> None:
            out, ref, fb = terms[0], refs[0], record.feedback[0]
            assert out is not None
            recorder.record(
                CYCLE_TOPIC,
                time.time_ns(),
                ControllerCycle(
                    cycle=record.index,
                    t=record.index * h,
                    ref_position=ref.position,
                    ref_velocity=ref.velocity,
                    ref_acceleration=ref.acceleration,
                    position=fb.position,
                    velocity=fb.velocity,
                    error=out.error,
                    velocity_error=out.velocity_error,
                    u_inertia=out.inertia,
                    u_friction=out.friction,
                    u_feedback=out.feedback,
                    u_extra=sum(out.extra),
                    u_total=out.total,
                    torque=record.torques[0],
                    fresh=fb.fresh,
                    slack=record.slack,
                ),
            )
            last = record.index == plan.cycles - 1
            if progress is not None and (record.index % every == 0 or last):
                progress(record.index + 1, plan.cycles)

        def starting(k: int) -> None:
            self.cycle = k
            quiet.sync_sent()

        stats = master.run(
            controller, plan.cycles, stop=stop, observer=observe, before_sync=starting
        )
        self.cycle = -1
        return stats
