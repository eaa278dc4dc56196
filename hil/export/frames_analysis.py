"""What a CAN log of a session tells without the recording: ``hil analyze FILE.asc``.

From the frames alone: the bus load (every frame over the log's span), the SYNC period and its
jitter (the nominal period from the SDO write of 0x1006 when the log holds it, else the median
interval), and the drive's reported feedback decoded from its TPDOs
(:class:`~hil.recording.pdo_decoder.FrameDecoder`) with the PDO mapping and the drive's
scaling the log's own SDO transfers set up (0x1600/0x1A00 mappings, 0x1400/0x1800 COB-IDs;
0x608F, 0x6076, 0x6092), or, without them, the plan given and drive units only. The EMCY frames
and power-state changes are listed. Not from frames: the reference and so every tracking
error, the controller's force terms, its deadlines and slack, the plant's truth.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from hil.analysis.report import analyze
from hil.analysis.result import BusLoad, Jitter
from hil.export.can_log import read_can_log
from hil.link.pdo_plan import PLANS
from hil.recording.in_memory import recording_of
from hil.recording.log_topic import LogEntry
from hil.recording.pdo_decoder import FrameDecoder
from hil.recording.reader import LOG_TIME
from hil.recording.schemas import FRAMES_TOPIC, PDO_TOPIC, Record
from protocols import codec, od
from protocols.codec import MappedObject, PdoMapping, dummy_object
from protocols.od import Index

__all__ = ["NOT_FROM_FRAMES", "FeedbackSummary", "FramesReport", "analyze_can_log", "format_frames"]

NOT_FROM_FRAMES: Final = (
    "position and velocity errors, reversal and zero-velocity errors (the reference is not on "
    "the bus)",
    "the controller's force terms (inertia, friction compensation, feedback)",
    "cycle deadlines and slack (the controller's clock is not on the bus)",
    "the plant's truth (friction force, applied force)",
)
_COB_INVALID: Final = 1 << 31
_PDO_BASES: Final = (
    ("RPDO", Index.RPDO1_COMMUNICATION, Index.RPDO1_MAPPING),
    ("TPDO", Index.TPDO1_COMMUNICATION, Index.TPDO1_MAPPING),
)


@dataclass(frozen=True, kw_only=True)
class FeedbackSummary:
    """The drive's feedback as its TPDOs reported it.

    :param samples: SYNC periods with PDO frames of the drive.
    :param si: the scaling was known (values in m, m/s); else drive units (counts, counts/s).
    :param position_min: smallest reported position [m or counts].
    :param position_max: largest reported position [m or counts].
    :param velocity_peak: largest |reported velocity| [m/s or counts/s].
    :param last_statusword: the last statusword reported.
    """

    samples: int
    si: bool
    position_min: float | None
    position_max: float | None
    velocity_peak: float | None
    last_statusword: int | None


@dataclass(frozen=True, kw_only=True)
class FramesReport:
    """What :func:`analyze_can_log` finds (s, bit/s; None where there is no value)."""

    file: str
    frames: int
    skipped_frames: int
    node_id: int
    pdo_mapping: str
    scaling: str
    sync_frames: int
    sync_period_source: str
    sync_period_median_s: float | None
    sync_period_min_s: float | None
    sync_period_max_s: float | None
    sync_jitter: Jitter
    bus: BusLoad
    feedback: FeedbackSummary
    events: tuple[str, ...]
    not_from_frames: tuple[str, ...] = field(default=NOT_FROM_FRAMES)

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON values."""
        return asdict(self)


def mappings_from_sdo(values: dict[tuple[int, int], int], node_id: int) -> dict[int, PdoMapping]:
    """The PDOs the SDO downloads of a log configured (the last value written to each entry,
    as a master leaves them), typed by the shipped dictionary (a dummy entry as the bytes it
    skips); COB-ID -> mapping, the valid PDOs only."""
    dictionary = od.load(node_id)
    found: dict[int, PdoMapping] = {}
    for _kind, com_base, map_base in _PDO_BASES:
        for n in range(4):
            cob = values.get((com_base + n, 1))
            count = values.get((map_base + n, 0))
            if cob is None or count is None or cob & _COB_INVALID or not count:
                continue
            entries = [values.get((map_base + n, sub)) for sub in range(1, count + 1)]
            if any(e is None for e in entries):
                continue
            mapping = []
            for entry in entries:
                assert entry is not None
                index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
                dummy = dummy_object(index, bits) if sub == 0 else None
                if dummy is not None:  # bytes that carry nothing: skipped when decoded
                    mapping.append(dummy)
                    continue
                if (index, sub) not in dictionary:
                    break
                mapping.append(
                    MappedObject(index, sub, bits, dictionary.entry(index, sub).data_type)
                )
            else:
                found[cob & 0x7FF] = tuple(mapping)
    return found


def _decode(
    frames: list[tuple[int, Record]], node_id: int, mappings: dict[int, PdoMapping]
) -> tuple[FrameDecoder, list[tuple[int, Record]], list[LogEntry]]:
    decoder = FrameDecoder(node_id, mappings)
    pdo: list[tuple[int, Record]] = []
    log: list[LogEntry] = []
    derived = []
    for log_time, frame in frames:
        out = decoder.frame(log_time, frame)  # type: ignore[arg-type]
        if out:
            derived += out
    derived += decoder.finish()
    for topic, log_time, record in derived:
        if topic == PDO_TOPIC:
            pdo.append((log_time, record))  # type: ignore[arg-type]
        else:
            log.append(record)  # type: ignore[arg-type]
    return decoder, pdo, log


def _finite(values: NDArray[np.float64]) -> NDArray[np.float64]:
    finite: NDArray[np.float64] = values[np.isfinite(values)]
    return finite


def _feedback(pdo: Any, si: bool) -> FeedbackSummary:
    position = _finite(pdo["position" if si else "position_raw"])
    velocity = _finite(pdo["velocity" if si else "velocity_raw"])
    statuswords = pdo["statusword"][pdo["statusword"] >= 0]
    return FeedbackSummary(
        samples=len(pdo),
        si=si,
        position_min=float(position.min()) if position.size else None,
        position_max=float(position.max()) if position.size else None,
        velocity_peak=float(np.abs(velocity).max()) if velocity.size else None,
        last_statusword=int(statuswords[-1]) if statuswords.size else None,
    )


def analyze_can_log(
    path: Path, *, node_id: int = 1, pdo: str | None = None, bitrate: int = 1_000_000
) -> FramesReport:
    """Analyse a python-can log of a session.

    :param node_id: the drive whose PDOs to decode.
    :param pdo: the plan (``standard``, ``compact``) to decode with when the log lacks the
        SDO transfers that mapped the PDOs; by default the log's own mapping, else standard.
    :param bitrate: CAN bit rate for the bus-load fraction, bit/s.
    :raises CanLogError: for a file python-can cannot read.
    """
    log = read_can_log(path)
    frames: list[tuple[int, Record]] = list(log.frames)
    first, _, _ = _decode(frames, node_id, {})  # the SDO transfers: mapping and scaling
    mappings = mappings_from_sdo(first.sdo_values, node_id) if pdo is None else {}
    if mappings:
        source = "from the log's SDO transfers"
    else:
        plan = PLANS[pdo or "standard"]
        mappings = plan.mappings(node_id)
        source = f"plan {plan.name} (given)" if pdo else "plan standard (not in the log)"
    decoder, pdo_records, events = _decode(frames, node_id, mappings)
    si = decoder.scaling is not None
    period_us = first.sdo_values.get((Index.COMMUNICATION_CYCLE_PERIOD, 0))
    nominal = period_us * 1e-6 if period_us else None
    recording = recording_of(path, {}, {FRAMES_TOPIC: frames, PDO_TOPIC: pdo_records})
    result = analyze(recording, bitrate=bitrate, nominal_period_s=nominal)
    f = recording.frames
    sync = (f["id"] == codec.SYNC_COB_ID) & ~f["extended"] & ~f["remote"]
    intervals = np.diff(f[LOG_TIME][sync]).astype(np.float64) * 1e-9
    return FramesReport(
        file=str(path),
        frames=len(frames),
        skipped_frames=log.skipped,
        node_id=node_id,
        pdo_mapping=source,
        scaling="from the log's SDO transfers" if si else "not in the log (drive units)",
        sync_frames=result.timing.sync_frames,
        sync_period_source="SDO 0x1006 in the log" if nominal else "median interval",
        sync_period_median_s=float(np.median(intervals)) if intervals.size else None,
        sync_period_min_s=float(intervals.min()) if intervals.size else None,
        sync_period_max_s=float(intervals.max()) if intervals.size else None,
        sync_jitter=result.timing.sync_jitter,
        bus=result.bus,
        feedback=_feedback(recording.pdo, si),
        events=tuple(f"{e.name}: {e.message}" for e in events),
    )


def _us(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value * 1e6:.1f} us"


def format_frames(report: FramesReport) -> str:
    """The report as text for humans (times in us, positions in um or counts)."""
    fb = report.feedback
    unit, scale = ("um", 1e6) if fb.si else ("counts", 1.0)
    vunit, vscale = ("mm/s", 1e3) if fb.si else ("counts/s", 1.0)

    def num(v: float | None, s: float) -> str:
        return "-" if v is None else f"{v * s:.1f}"

    bus = report.bus
    load = (
        "-"
        if bus.load_worst is None
        else f"{bus.load_worst:.1%} worst, {bus.load_nominal:.1%} nominal"
    )
    j = report.sync_jitter
    lines = [
        f"{report.file}: CAN log, {report.frames} frames"
        + (f" ({report.skipped_frames} error/FD frames left out)" if report.skipped_frames else ""),
        f"bus load: {load} of {bus.bitrate_bit_per_s} bit/s over {bus.duration_s:.3f} s",
        f"SYNC: {report.sync_frames} frames, period median {_us(report.sync_period_median_s)} "
        f"(min {_us(report.sync_period_min_s)}, max {_us(report.sync_period_max_s)}); jitter "
        f"from {_us(j.period_s)} ({report.sync_period_source}): p50 {_us(j.p50_s)}, "
        f"p99 {_us(j.p99_s)}, max {_us(j.max_s)}",
        f"drive node {report.node_id}: PDO mapping {report.pdo_mapping}; scaling {report.scaling}",
        f"  reported feedback in {fb.samples} SYNC periods: position {num(fb.position_min, scale)}"
        f" .. {num(fb.position_max, scale)} {unit}, peak |velocity| "
        f"{num(fb.velocity_peak, vscale)} {vunit}"
        + ("" if fb.last_statusword is None else f", last statusword 0x{fb.last_statusword:04X}"),
        f"events ({len(report.events)}):",
        *(f"  {e}" for e in report.events),
        "not computable from frames alone:",
        *(f"  {what}" for what in report.not_from_frames),
    ]
    return "\n".join(lines)
