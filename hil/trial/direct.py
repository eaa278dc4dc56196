"""The direct engine: a trial stepped in one process, without a bus.

The same controller and compensator (:class:`~hil.trial.controller.AxesController`), the same
drive application (:class:`~drive_emulator.direct_drive.DirectDrive`: the emulated drive's
cycle on its own object store, with its per-mille torque and counts conversions and its
monitors) and the same plant with the same seed (command latency, quantization, jitter, ripple)
as a lockstep trial, in the lockstep order: cycle ``k`` applies the force the controller sent
in cycle ``k - 1``, advances the plant one period 0x1006 and hands its feedback to the
controller. The results equal the lockstep engine's for the same trial and seed, bit for bit
(tested), at a fraction of the cost; nothing is sent, so there are no CAN frames: the
recording (when asked for) holds the controller cycles, the drive's truth and the metadata
(``engine = "direct"``) and the log of its events (start, power-state changes of the drive's
statusword, the EMCY of a fault as the drive would send it, end), and its frames and PDO topics
are empty. The controller side's supervision is the same too (:mod:`hil.control.supervisor`,
through the controller): a trip ends the run at the same cycle with the same reason (no
deadlines here: nothing runs on the wall clock), and the drives are stopped as the bus
engines' master stops them: zero torque, the quick stop, cycles of zero torque while they brake
(at most ``QUICK_STOP_TIME``), then disable.
"""

from __future__ import annotations

import gc
import heapq
import math
import operator
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from drive_emulator.direct_drive import DirectDrive
from drive_emulator.host import build_axes
from drive_emulator.presets import load_preset
from hil.link.cyclic import (
    QUICK_STOP_TIME,
    CycleRecord,
    StopSignal,
    TripError,
    braking,
    stop_drives,
)
from hil.link.direct import DirectLink
from hil.link.mode import Mode
from hil.recording import Recorder, Recording
from hil.recording.in_memory import recording_of
from hil.recording.log_topic import LogEntry, emcy_entry, power_state, state_change_entry
from hil.recording.run_summary import RUN_METADATA, trial_outcome
from hil.recording.schemas import CYCLE_TOPIC, TRUTH_TOPIC, Record
from hil.stop import stop_reason
from hil.trial.controller import AxesController
from hil.trial.prepare import PreparedTrial, recording_metadata
from hil.trial.runner import Progress, TrialResult
from hil.trial.story import end_entries, logged_warnings, start_entry
from kernel.errors import ConfigError
from protocols import codec
from protocols.cia402 import PowerState
from protocols.truth import drive_truth

__all__ = ["DirectRun", "run_direct"]

ENGINE = "direct"

_WRITE_BATCH = 4096
"""Records handed to the recorder between two writes in this thread (well below its queue)."""


@dataclass(frozen=True)
class DirectRun:
    """A trial run by the direct engine: its result and its recording, held in memory (the
    same tables a file of it reads back as; frames empty)."""

    result: TrialResult
    recording: Recording


@dataclass
class _Records:
    """What the cycles produced, with log times [ns since the epoch]."""

    cycles: list[tuple[int, Record]] = field(default_factory=list)
    truth: list[tuple[int, Record]] = field(default_factory=list)
    log: list[LogEntry] = field(default_factory=list)
    states: dict[int, tuple[int, PowerState | None]] = field(default_factory=dict)
    """Node -> its last statusword and the power state logged for it."""


def _drives(trial: PreparedTrial) -> tuple[list[DirectDrive], list[DirectDrive]]:
    """The emulated drives the lockstep engine would start for ``trial``: one per axis of the
    preset (with the trial's plant overrides), numbered from the trial's node id, each seeded
    as the drive process seeds it; the one at the trial's node id, and the others (they get
    every SYNC and no command, as the nodes the trial does not enable on the bus); a
    multi-axis trial controls the drive of each of its axes, in node-id order."""
    spec = trial.spec
    axes = build_axes(load_preset(spec.plant, spec.plant_overrides), spec.node_id, spec.seed)
    if axes[-1].node_id > 127:
        raise ConfigError(
            spec.source, "node_id", f"{len(axes)} axes do not fit from node id {spec.node_id}"
        )
    drives = {a.node_id: DirectDrive(a.node_id, a.axis) for a in axes}
    wanted = [a.spec.node_id for a in trial.axis_trials()]
    missing = [n for n in wanted if n not in drives]
    if missing:
        raise ConfigError(
            spec.source, "node_id", f"node ids of plant {spec.plant}'s drives "
            f"({', '.join(map(str, drives))}), got {', '.join(map(str, missing))}",
        )  # fmt: skip
    return [drives[n] for n in wanted], [d for n, d in drives.items() if n not in wanted]


def _check(trial: PreparedTrial) -> None:
    spec = trial.spec
    if not trial.emulated:
        raise ConfigError(spec.source, "bus", "no [bus] table: the direct engine has no bus")
    if spec.mode is not Mode.LOCKSTEP:
        raise ConfigError(
            spec.source, "mode", f"lockstep for the direct engine, got {spec.mode.value!r}"
        )


def run_direct(
    trial: PreparedTrial,
    *,
    record: bool = False,
    truth: bool | None = None,
    stop: StopSignal | None = None,
    progress: Progress | None = None,
) -> DirectRun:
    """Run ``trial`` on the direct engine; with ``record`` also write its recording to the
    trial's output file. ``truth`` keeps the drives' ground truth (one record per cycle and
    drive, as the bus engine records it; by default when recording: no metric needs it, and
    it costs about a quarter of the run). ``stop`` ends the cycles at
    a cycle boundary, or the start-up before the drives are enabled or the first cycle; the
    drive then gets zero torque and is disabled, as on the bus."""
    _check(trial)
    if truth is None:
        truth = record
    spec, plan = trial.spec, trial.plan
    drives, others = _drives(trial)
    links = [DirectLink(drive, plan=trial.pdo) for drive in drives]
    for link in links:
        link.connect()
        link.configure(1.0 / plan.rate, spec.position_limits)
    records = _Records()
    records.log.append(start_entry(trial, ENGINE))
    # as the lockstep master does: the young generations are still collected, but a full
    # pass no longer walks every object of the set-up (or of the worker process hosting it)
    freezing = gc.isenabled() and gc.get_freeze_count() == 0
    started = time.perf_counter()
    cycles, aborted = 0, ""
    faulted: list[DirectLink] = []
    error: Exception | None = None  # one that ended the cycles: recorded, then raised
    try:
        for link in links:  # inside: a drive enabled before another's enable failed is stopped
            if stop is not None and stop.is_set():
                break
            link.enable()
        if freezing:
            gc.freeze()
        started = time.perf_counter()
        if stop is None or not stop.is_set():
            with logged_warnings(records.log.append):
                try:
                    cycles, aborted = _loop(trial, drives, others, links, records, truth, stop,
                                            progress)  # fmt: skip
                except Exception as err:  # as on the bus: the recording says so, then raised
                    error, aborted = err, f"{type(err).__name__}: {err}"
                    cycles = len(records.cycles) // len(links)  # one record per axis
            faulted = [link for link in links if link.fault() is not None]
    finally:
        wall_time = time.perf_counter() - started
        if freezing and gc.get_freeze_count():
            gc.unfreeze()
        problems = stop_drives(links)  # every drive its zero torque and disable, each its own try
    _log_final_states(records, drives)
    outcome = trial_outcome(
        cycles=cycles, planned_cycles=plan.cycles, aborted=aborted, problems=problems,
        stopped=stop is not None and stop.is_set(), stopped_by=stop_reason(stop),
        fault_codes=[c for link in faulted for c in link.fault_codes() if c],
        faulted=bool(faulted),
    )  # fmt: skip
    aborted = "; ".join(p for p in (aborted, *problems) if p)
    result = TrialResult(
        output=plan.output,
        cycles=cycles,
        planned_cycles=plan.cycles,
        stopped_early=cycles < plan.cycles,
        lost_feedback=0,
        missed_deadlines=0,
        wall_time=wall_time,
        truth_records=len(records.truth),
        frames_sent=0,
        frames_received=0,
        dropped_records=0,
        rate=plan.rate,
        aborted=aborted,
        outcome=outcome,
    )
    metadata = recording_metadata(spec, plan, engine=ENGINE)
    metadata[RUN_METADATA] = result.metadata()
    topics = {CYCLE_TOPIC: records.cycles, TRUTH_TOPIC: records.truth}
    records.log += end_entries(result)
    if record:
        result = _write(trial, metadata, topics, records.log, result)
    if error is not None:
        raise error
    return DirectRun(result, recording_of(plan.output, metadata, topics, records.log))


def _loop(
    trial: PreparedTrial,
    drives: list[DirectDrive],
    others: list[DirectDrive],
    links: list[DirectLink],
    records: _Records,
    truth: bool,
    stop: StopSignal | None,
    progress: Progress | None,
) -> tuple[int, str]:
    """The cycles; returns how many ran and why they ended early (empty if they did not).
    Each cycle: every controlled drive's SYNC (in node-id order), then the idle ones', then
    every axis' control, as the lockstep master and the drive process order them."""
    controller = AxesController(trial, [link.force_limit for link in links])
    control, records_of = controller.control, controller.records
    cycles = trial.plan.cycles
    every = max(1, cycles // 200)
    cycle_list, truth_list = records.cycles, records.truth
    clock, wall_ns = time.perf_counter, time.time_ns
    pairs = list(zip(drives, links, strict=True))
    start = clock()
    for k in range(cycles):
        if stop is not None and stop.is_set():
            return k, ""
        sync_time = clock() - start
        for _, link in pairs:
            link.sync()
        now = wall_ns()
        if truth:
            _truth_cycle(truth_list, now, pairs, others)
        feedback = tuple([link.feedback() for link in links])
        faults = []  # every drive that faulted this cycle has its EMCY on the log, as on a bus
        for (drive, link), seen in zip(pairs, feedback, strict=True):
            _log_state(records, now, link.node_id, seen.statusword)
            fault = link.fault()
            if fault is not None:
                _log_fault(records.log, now, drive)
                faults.append(fault)
        if faults:
            # as the bus engine's master: a faulted drive brakes in its own reaction (0x605E)
            # on the cycles that follow, the other axes of the machine stop (not coast)
            stopping = [(d, link) for d, link in pairs if link.fault() is None]
            _quick_stop(pairs, stopping, others, records, truth, trial.plan.rate)
            return k, faults[0]
        try:  # the supervision: a trip stops every drive quickly, the reason ends the run
            forces = control(k, feedback)
        except TripError as trip:
            # recorded too: the feedback that tripped, no force sent (the quick stop's zero)
            zero = (0.0,) * len(links)
            for cycle in records_of(CycleRecord(k, sync_time, feedback, zero, math.nan)):
                cycle_list.append((now, cycle))
            _quick_stop(pairs, pairs, others, records, truth, trial.plan.rate)
            return k, str(trip)
        sent = tuple([link.send_force(f) for link, f in zip(links, forces, strict=True)])
        for cycle in records_of(CycleRecord(k, sync_time, feedback, sent, math.nan)):
            cycle_list.append((now, cycle))
        if progress is not None and (k % every == 0 or k == cycles - 1):
            progress(k + 1, cycles)
    return cycles, ""


def _quick_stop(
    pairs: list[tuple[DirectDrive, DirectLink]],
    stopping: list[tuple[DirectDrive, DirectLink]],
    others: list[DirectDrive],
    records: _Records,
    truth: bool,
    rate: float,
) -> None:
    """After a trip or a drive's fault, as the bus engine's master: every drive of ``pairs``
    its zero torque, in force by one cycle, then each of ``stopping`` its quick stop; then
    cycles of every drive (zero torque, the drives' truth recorded) until none is braking
    (enabled, in its quick stop or its fault reaction), for at most ``QUICK_STOP_TIME`` of
    cycles after the first; disabling follows as after any run."""
    for _, link in pairs:
        link.send_force(0.0)
    _stop_cycle(pairs, others, records, truth)
    for _, link in stopping:
        link.quick_stop()
    for _ in range(math.ceil(QUICK_STOP_TIME * rate)):
        _stop_cycle(pairs, others, records, truth)
        if not any(braking(drive.statusword) for drive, _ in pairs):
            return


def _stop_cycle(
    pairs: list[tuple[DirectDrive, DirectLink]],
    others: list[DirectDrive],
    records: _Records,
    truth: bool,
) -> None:
    """One cycle of the quick stop: every drive's SYNC, its state on the log, the truth."""
    now = time.time_ns()
    for _, link in pairs:
        link.sync()
        _log_state(records, now, link.node_id, link.feedback().statusword)
    if truth:
        _truth_cycle(records.truth, now, pairs, others)


def _truth_cycle(
    truth: list[tuple[int, Record]],
    now: int,
    pairs: list[tuple[DirectDrive, DirectLink]],
    others: list[DirectDrive],
) -> None:
    """The truth of this cycle of every drive at ``now`` [ns]: the controlled ones (stepped
    already), then the idle ones, stepped here with zero torque (nothing of theirs reaches the
    controlled axes)."""
    for drive, link in pairs:
        truth.append((now, drive_truth(drive.truth(), link.node_id)))
    for other in others:
        other.sync(0)
        truth.append((now, drive_truth(other.truth(), other.node_id)))


def _log_state(records: _Records, now: int, node_id: int, statusword: int) -> None:
    """A power-state change of drive ``node_id`` seen in its ``statusword``, on the log."""
    last, state = records.states.get(node_id, (-1, None))
    if statusword == last:
        return
    entry = state_change_entry(now, node_id, state, statusword)
    if entry is not None:
        records.log.append(entry)
        state = power_state(statusword)
    records.states[node_id] = (statusword, state)


def _log_final_states(records: _Records, drives: list[DirectDrive]) -> None:
    """The state each drive ended in once stopped (a fault reaction runs to FAULT then)."""
    now = time.time_ns()
    for drive in drives:
        _log_state(records, now, drive.node_id, drive.statusword)


def _log_fault(log: list[LogEntry], now: int, drive: DirectDrive) -> None:
    """The EMCY a drive on the bus would send for its fault."""
    fault = drive.fault
    if fault is None:
        return
    data = codec.encode_emcy(codec.Emcy(int(fault.code), int(fault.register), fault.manufacturer))
    entry = emcy_entry(now, drive.node_id, data)
    if entry is not None:
        log.append(entry)


def _write(
    trial: PreparedTrial,
    metadata: dict[str, dict[str, str]],
    topics: dict[str, list[tuple[int, Record]]],
    log: list[LogEntry],
    result: TrialResult,
) -> TrialResult:
    """The recording file of a direct run (no frames), written in this thread."""
    spec, plan = trial.spec, trial.plan
    plan.output.parent.mkdir(parents=True, exist_ok=True)
    attachments = [(Path(spec.source).name, spec.text.encode("utf-8"), "application/toml")]
    run = metadata.pop(RUN_METADATA)
    with Recorder(
        plan.output, metadata=metadata, attachments=attachments, overwrite=trial.force
    ) as recorder:
        for entry in log:
            recorder.log(entry)
        in_time_order = heapq.merge(
            *([(t, topic, r) for t, r in records] for topic, records in topics.items()),
            key=operator.itemgetter(0),
        )
        for i, (log_time, topic, record) in enumerate(in_time_order, start=1):
            recorder.record(topic, log_time, record)
            if i % _WRITE_BATCH == 0:
                # write_some returns 0 while the writer thread holds the file: wait for it
                # then instead of queueing on (a full queue drops records; nothing here is a
                # control loop that must not wait)
                while recorder.stats.queued > _WRITE_BATCH:
                    if not recorder.write_some(_WRITE_BATCH):
                        time.sleep(0.001)
                while recorder.write_some(_WRITE_BATCH):
                    pass
        recorder.add_metadata(RUN_METADATA, run)
    metadata[RUN_METADATA] = run
    return replace(result, dropped_records=recorder.stats.dropped)
