"""What the pictures of a recording draw: its axes (one controller and one drive each), the
reversals and zero-velocity regions of each, and the label naming the recording in a legend.

A recording of today's trials has one controlled axis: its controller cycles are the whole
``/controller/cycle`` topic, its drive truth the ``/drive/truth`` records of the trial's node id
(a preset with more axes streams the idle ones too). A recording whose controller cycles carry
a ``node_id`` column (two controllers on one bus) has one axis per node id. Axis names are the
plant preset's (its ``[axes.NAME]`` tables, in order, numbered from the trial's node id).
"""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.analysis.compare import comparison_row, compensation_label, resolved_trial
from hil.analysis.contour import NODE_COLUMN, axis_tables
from hil.analysis.metrics import Reversal, ZeroVelocityRegion, reversal_errors
from hil.analysis.metrics import zero_velocity_regions as find_zero_velocity_regions
from hil.analysis.report import AnalysisResult, analyze
from hil.recording.errors import RecordingFormatError
from hil.recording.reader import Recording, Table, read_recording
from hil.recording.schemas import CYCLE_TOPIC

__all__ = ["AxisSeries", "RecordingSeries", "read_series", "recording_series", "unique_stems"]


@dataclass(frozen=True)
class AxisSeries:
    """One controlled axis of a recording, SI.

    :param name: the axis' name in the plant preset (``"z"``, ``"x"``), else ``node N``.
    :param node_id: the drive's CANopen node id.
    :param cycles: the axis' controller cycles (the columns of ``/controller/cycle``).
    :param truth: the drive's ground truth (``/drive/truth`` of its node), None when the
        recording has none (a real drive, or the truth was not kept).
    :param reversals: the reversals of its reference velocity (±0.1 s windows).
    :param regions: its zero-velocity regions by the recorded pattern (±0.1 s windows).
    """

    name: str
    node_id: int
    cycles: Table
    truth: Table | None
    reversals: tuple[Reversal, ...]
    regions: tuple[ZeroVelocityRegion, ...]


@dataclass(frozen=True)
class RecordingSeries:
    """A recording as the pictures see it.

    :param stem: the file's name without ``.mcap``: the first part of each picture's name.
    :param label: trial and compensation (``hapticmaster-pd-gms: gms``), for legends/titles.
    :param axes: its controlled axes, in node-id order.
    :param recording: the recording read.
    :param analysis: its metrics.
    """

    stem: str
    label: str
    axes: tuple[AxisSeries, ...]
    recording: Recording
    analysis: AnalysisResult


def _axis_names(recording: Recording, first_node: int) -> dict[int, str]:
    """Node id -> axis name, from the plant preset kept in the recording's metadata."""
    text = recording.metadata.get("plant", {}).get("preset_toml", "")
    try:
        axes = tomllib.loads(text).get("axes", {}) if text else {}
    except tomllib.TOMLDecodeError:
        return {}
    if not isinstance(axes, dict):
        return {}
    return {first_node + i: str(name) for i, name in enumerate(axes)}


def _rows(table: Table, mask: np.ndarray[Any, np.dtype[np.bool_]]) -> Table:
    return Table(table.topic, {name: column[mask] for name, column in table.columns.items()})


def _axis(name: str, node_id: int, cycles: Table, truth: Table | None) -> AxisSeries:
    t, error = cycles["t"], cycles["error"]
    reversals = reversal_errors(
        t, cycles["ref_velocity"], error, velocity_error=cycles["velocity_error"]
    )
    regions = find_zero_velocity_regions(t, cycles["pattern"], error)
    return AxisSeries(name, node_id, cycles, truth, tuple(reversals), tuple(regions))


def recording_series(
    recording: Recording, analysis: AnalysisResult, stem: str | None = None
) -> RecordingSeries:
    """The axes, windows and label of ``recording`` (with its ``analysis``, for the label's
    compensation and the report).

    :raises RecordingFormatError: the recording holds no controller cycle (not a trial of the
        bench, or one cut before its first cycle).
    """
    cycles = recording.cycles
    if not len(cycles):
        raise RecordingFormatError(
            recording.path,
            f"holds no {CYCLE_TOPIC} message; expected a trial recording of the bench",
        )
    resolved = resolved_trial(recording)
    trial_node = resolved.get("node_id")
    first = trial_node if isinstance(trial_node, int) else 1
    names = _axis_names(recording, first)
    truth_nodes = recording.truth[NODE_COLUMN] if len(recording.truth) else None
    axes: list[AxisSeries] = []
    for node, own in axis_tables(cycles, first).items():  # an older recording's: node -1
        truth = None
        if truth_nodes is not None and (truth_nodes == node).any():
            truth = _rows(recording.truth, truth_nodes == node)
        axes.append(_axis(names.get(node, f"node {node}"), node, own, truth))
    row = comparison_row(recording, analysis)
    label = f"{row.trial or recording.path.stem}: {compensation_label(row)}"
    name = recording.path.name.removesuffix(".mcap") if stem is None else stem
    return RecordingSeries(name, label, tuple(axes), recording, analysis)


def read_series(path: Path) -> RecordingSeries:
    """Read the recording at ``path`` (also one cut short), analyse it and take its series.

    :raises BenchError: the file is missing, unreadable, not MCAP or no trial of the bench
        (:func:`hil.recording.reader.read_recording`, :func:`recording_series`).
    """
    recording = read_recording(path)
    return recording_series(recording, analyze(recording))


def unique_stems(series: Sequence[RecordingSeries], reserved: Sequence[str] = ()) -> list[str]:
    """Picture-name stems for several recordings, unique among themselves and apart from
    ``reserved`` (the overlays' stem): a recording's own stem, or the first of ``STEM-2``,
    ``STEM-3`` ... not yet taken (two files ``a.mcap`` from two folders beside an ``a-2.mcap``,
    or an ``overlay.mcap``)."""
    taken = set(reserved)
    out = []
    for s in series:
        stem, n = s.stem, 1
        while stem in taken:
            n += 1
            stem = f"{s.stem}-{n}"
        taken.add(stem)
        out.append(stem)
    return out
