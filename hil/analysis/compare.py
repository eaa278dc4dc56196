"""One row per recording, for comparing compensators: ``hil compare`` and ``hil reproduce``.

A row names the trial, how it ended (its outcome: only ``completed`` is a whole trial, the
figures of any other cover what ran), its controller, compensator and disturbance observer
(from the recording's ``trial`` metadata, the resolved trial as JSON) and gives the figures of
:func:`hil.analysis.report.analyze`: peak and RMS position error, peak velocity error over the
whole trial, and at the velocity reversals (±window) the worst position error and the peak
velocity error.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

from hil.analysis.report import AnalysisResult, analyze
from hil.recording.reader import Recording


@dataclass(frozen=True)
class ComparisonRow:
    """One recording's figures: errors in m and m/s (NaN where the recording has none)."""

    file: str
    trial: str
    controller: str
    compensator: str
    dob_hz: float  # NaN: no observer
    cycles: int
    truncated: bool
    outcome: str  # completed, stopped, aborted, fault, unfinished
    outcome_reason: str  # why, one line ("" for a completion)
    peak_position_error_m: float
    rms_position_error_m: float
    peak_velocity_error_m_per_s: float
    reversal_count: int
    reversal_position_error_m: float
    reversal_velocity_error_m_per_s: float


def _float(value: Any) -> float:
    return float(value) if isinstance(value, int | float) else math.nan


def _or_nan(value: float | None) -> float:
    return math.nan if value is None else value


def resolved_trial(recording: Recording) -> Mapping[str, Any]:
    """The resolved trial of a recording (its ``trial`` metadata's ``resolved`` JSON object;
    empty if it has none or it is no object)."""
    text = recording.metadata.get("trial", {}).get("resolved", "")
    try:
        value = json.loads(text) if text else {}
    except json.JSONDecodeError:
        return {}
    return value if isinstance(value, dict) else {}


def comparison_row(recording: Recording, report: AnalysisResult | None = None) -> ComparisonRow:
    """The row of one recording (read with :func:`hil.recording.reader.read_recording`), from
    its analysis (made here unless given)."""
    report = analyze(recording) if report is None else report
    resolved = resolved_trial(recording)
    dob = resolved.get("dob")
    return ComparisonRow(
        file=str(recording.path),
        trial=recording.metadata.get("trial", {}).get("name", ""),
        controller=str(resolved.get("controller_kind", "")),
        compensator=str(resolved.get("compensator_kind", "")),
        dob_hz=_float(dob.get("bandwidth")) if isinstance(dob, dict) else math.nan,
        cycles=report.integrity.cycles,
        truncated=report.integrity.truncated,
        outcome=report.outcome.kind,
        outcome_reason=report.outcome.text if report.outcome.kind != "completed" else "",
        peak_position_error_m=_or_nan(report.tracking.peak_position_error_m),
        rms_position_error_m=_or_nan(report.tracking.rms_position_error_m),
        peak_velocity_error_m_per_s=_or_nan(report.tracking.peak_velocity_error_m_per_s),
        reversal_count=report.reversals.count,
        reversal_position_error_m=_or_nan(report.reversals.worst_error_m),
        reversal_velocity_error_m_per_s=_or_nan(report.reversals.peak_velocity_error_m_per_s),
    )


def _um(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value * 1e6:.1f}"


def _mm_s(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value * 1e3:.2f}"


def compensation_label(row: ComparisonRow) -> str:
    """The row's compensator and disturbance observer, e.g. ``gms + DOB 20 Hz`` (``?``: none
    recorded)."""
    text = row.compensator or "?"
    if not math.isnan(row.dob_hz):
        text += f" + DOB {row.dob_hz:g} Hz"
    return text


MARKDOWN_HEADER = (
    "| trial | outcome | controller | compensation | peak position error [µm] "
    "| RMS position error [µm] | peak velocity error [mm/s] | reversal position error [µm] "
    "| reversal velocity error [mm/s] |"
)


def _not_completed(rows: Sequence[ComparisonRow]) -> list[str]:
    """A note per row whose trial did not complete: its figures are not a trial's result."""
    return [f"{r.trial}: {r.outcome_reason}" for r in rows if r.outcome != "completed"]


def to_markdown(rows: Sequence[ComparisonRow]) -> str:
    """A Markdown table (µm, mm/s); a truncated recording is marked in the trial column, a
    trial that did not complete by its outcome, and said why below the table."""
    lines = [MARKDOWN_HEADER, "|" + "---|" * 9]
    for r in rows:
        name = r.trial + (" (truncated)" if r.truncated else "")
        lines.append(
            f"| {name} | {r.outcome} | {r.controller} | {compensation_label(r)} "
            f"| {_um(r.peak_position_error_m)} | {_um(r.rms_position_error_m)} "
            f"| {_mm_s(r.peak_velocity_error_m_per_s)} "
            f"| {_um(r.reversal_position_error_m)} | {_mm_s(r.reversal_velocity_error_m_per_s)} |"
        )
    notes = _not_completed(rows)
    if notes:
        lines += ["", "Not completed (figures of what ran):", *(f"- {n}" for n in notes)]
    return "\n".join(lines)


def to_text(rows: Sequence[ComparisonRow]) -> str:
    """Aligned columns for a terminal (µm, mm/s)."""
    header = ("trial", "outcome", "controller", "compensation", "peak µm", "rms µm",
              "peak mm/s", "rev µm", "rev mm/s")  # fmt: skip
    table = [header] + [
        (
            r.trial + ("*" if r.truncated else ""),
            r.outcome,
            r.controller,
            compensation_label(r),
            _um(r.peak_position_error_m),
            _um(r.rms_position_error_m),
            _mm_s(r.peak_velocity_error_m_per_s),
            _um(r.reversal_position_error_m),
            _mm_s(r.reversal_velocity_error_m_per_s),
        )
        for r in rows
    ]
    widths = [max(len(line[i]) for line in table) for i in range(len(header))]
    out = ["  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)).rstrip()
           for line in table]  # fmt: skip
    if any(r.truncated for r in rows):
        out.append("* truncated recording (figures from its complete chunks)")
    out += [f"not completed, {n}" for n in _not_completed(rows)]
    return "\n".join(out)


def _plain(row: ComparisonRow) -> dict[str, Any]:
    return {
        k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(row).items()
    }


def to_json(rows: Sequence[ComparisonRow]) -> str:
    """A JSON list of rows, SI units, null for missing figures."""
    return json.dumps([_plain(r) for r in rows], indent=2)


def to_csv(rows: Sequence[ComparisonRow]) -> str:
    """CSV with a header row, SI units, empty cells for missing figures."""
    buffer = io.StringIO()
    names = [f.name for f in fields(ComparisonRow)]
    writer = csv.DictWriter(buffer, fieldnames=names, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("" if v is None else v) for k, v in _plain(r).items()})
    return buffer.getvalue()
