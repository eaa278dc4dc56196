"""``hil report``: one self-contained HTML page of recordings.

The page needs nothing but itself: the style is inline, there is no script, and every picture
is a PNG in a ``data:`` URI. Per recording: its trial settings (from the recording's
metadata), its metrics (:func:`hil.analysis.analyze`, in µm and mm/s) and its pictures
(:mod:`hil.plots.recording_plots`). A group of several recordings (a folder, or the files
given) also gets the comparison table (:mod:`hil.analysis.compare`) and the overlays; a
``hil reproduce`` folder its table beside the document's, with the document's statements
marked ``holds`` or ``FAILS`` (:mod:`hil.report.reproduce`). Every text is escaped.
"""

from __future__ import annotations

import base64
import json
import math
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from html import escape
from typing import TYPE_CHECKING, Any, Final

from hil import __version__
from hil.analysis.compare import (
    ComparisonRow,
    comparison_row,
    compensation_label,
    resolved_trial,
)
from hil.analysis.result import AnalysisResult
from hil.plots import style
from hil.plots.recording_plots import OVERLAY, Named, overlay_figures, recording_figures
from hil.plots.series import RecordingSeries, unique_stems

if TYPE_CHECKING:
    from hil.report.reproduce import Reproduction

__all__ = ["Group", "metrics_rows", "report_page", "settings_rows"]

_CSS: Final = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f3f3f3; }
figure { margin: 1em 0; } figure img { max-width: 100%; height: auto; }
figcaption { font-size: 0.85em; color: #555; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; }
.holds { color: #1a7f37; } .fails { color: #cf222e; font-weight: bold; }
.warning { color: #9a6700; } code { font-size: 0.85em; }
"""


@dataclass(frozen=True)
class Group:
    """Recordings shown together: a folder's, or the files given on the command line.

    :param title: e.g. the folder's path.
    :param series: its recordings, read.
    :param reproduction: the ``hil reproduce`` matrix of a folder that is one
        (:func:`hil.report.reproduce.reproduction`), else None.
    """

    title: str
    series: tuple[RecordingSeries, ...]
    reproduction: Reproduction | None = None


def _figure_html(name: str, fig: Any, caption: str) -> str:
    data = base64.b64encode(style.encode(fig, "png")).decode("ascii")
    fig.clear()
    return (
        f'<figure><img src="data:image/png;base64,{data}" alt="{escape(name)}">'
        f"<figcaption>{escape(caption)}</figcaption></figure>"
    )


_CAPTIONS: Final = {
    "error": "Position and velocity error over time; dashed: reversals of the reference "
    "velocity, shaded: zero-velocity regions.",
    "zoom": "Position error around each reversal / zero-velocity region (±0.1 s).",
    "forces": "The total commanded force against the force the drive applied; the terms of "
    "the total (feedforward, friction compensation, feedback, extra terms such as a "
    "disturbance observer); the friction compensation against the plant's true friction.",
    "xy": "XY path with the radial error magnified around the reference circle.",
    "polar": "Radial error over the angle (dashed: zero).",
}


def _figures(named: Iterable[Named]) -> Iterator[str]:
    for name, fig in named:
        kind = name.rsplit(".", 1)[-1]
        yield _figure_html(name, fig, f"{name}: {_CAPTIONS.get(kind, '')}")


_NUM: Final = ' class="num"'


def _table(header: Sequence[str], rows: Iterable[Sequence[str]], numeric: int = 0) -> str:
    """An HTML table; the columns from ``numeric`` on are right-aligned (0: none)."""
    out = ["<table><thead><tr>", *(f"<th>{escape(h)}</th>" for h in header), "</tr></thead><tbody>"]
    for row in rows:
        cells = [
            f"<td{_NUM if numeric and i >= numeric else ''}>{escape(c)}</td>"
            for i, c in enumerate(row)
        ]
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _compact(value: Any) -> str:
    if value is None:
        return "none"
    if value == {}:
        return "(its defaults)"
    return value if isinstance(value, str) else json.dumps(value, separators=(", ", ": "))


def _kind(resolved: Mapping[str, Any], name: str) -> str:
    """A component's kind and its parameters, e.g. ``pd {"k": 3e5}``."""
    return f"{resolved.get(name + '_kind', '')} {_compact(resolved.get(name))}"


def settings_rows(series: RecordingSeries) -> list[tuple[str, str]]:
    """The trial settings shown for a recording: (setting, value) from its metadata."""
    meta = series.recording.metadata
    trial, plant, run = meta.get("trial", {}), meta.get("plant", {}), meta.get("run", {})
    resolved = resolved_trial(series.recording)
    overrides = plant.get("overrides", "")
    changed = "" if overrides in ("", "{}") else f" with {overrides}"
    mass = resolved.get("feedforward_mass", "")
    speed = _number(run.get("real_time_factor"), ".2f")
    ran = f"{run.get('cycles', '?')} cycles in {_number(run.get('wall_time_s'), '.2f')} s"
    aborted = f", aborted: {run['aborted']}" if run.get("aborted") else ""
    rows = [
        ("trial", trial.get("name", "")),
        ("description", str(resolved.get("description", ""))),
        ("plant", plant.get("preset", "") + changed),
        ("axes", ", ".join(f"{a.name} (node {a.node_id})" for a in series.axes)),
        ("controller", _kind(resolved, "controller")),
        ("feedforward", f"{resolved.get('feedforward_kind', '')}, mass {mass} kg"),
        ("compensator", _kind(resolved, "compensator")),
        ("disturbance observer", _compact(resolved.get("dob"))),
        ("reference", _kind(resolved, "reference")),
        ("engine", trial.get("engine", "")),
        ("mode", trial.get("mode", "")),
        ("rate", f"{trial.get('rate_hz', '')} Hz"),
        ("seed", trial.get("seed", "")),
        ("duration", f"{_duration(trial)} s ({trial.get('cycles', '?')} cycles planned)"),
        ("PDO plan", trial.get("pdo", "")),
        ("run", f"{ran} ({speed}x real time){aborted}"),
        ("software", ", ".join(f"{k} {v}" for k, v in meta.get("software", {}).items())),
    ]
    return [(k, v) for k, v in rows if v.strip()]


def _duration(trial: Mapping[str, str]) -> str:
    try:
        return f"{int(trial['cycles']) / float(trial['rate_hz']):g}"
    except (KeyError, ValueError, ZeroDivisionError):
        return "?"


def _number(value: Any, fmt: str, scale: float = 1.0) -> str:
    try:
        x = float(value) * scale
    except (TypeError, ValueError):
        return "n/a"
    return "n/a" if not math.isfinite(x) else format(x, fmt)


def metrics_rows(analysis: AnalysisResult) -> list[tuple[str, str]]:
    """The metrics shown for a recording: (metric, value with its unit), µm and mm/s."""
    um, mm_s, us = style.MICROMETRES, style.MM_PER_S, 1e6
    tr, rev, zv = analysis.tracking, analysis.reversals, analysis.zero_velocity
    tm, bus, integrity = analysis.timing, analysis.bus, analysis.integrity
    status = "truncated: " + integrity.problem if integrity.truncated else "whole"
    if integrity.problem and not integrity.truncated:
        status += f" ({integrity.problem})"
    regions = ", ".join(f"{z.pattern} {_number(z.peak_error_m, '.1f', um)} µm" for z in zv.each[:8])
    regions = (": " + regions if regions else "") + (", ..." if zv.count > 8 else "")
    records = (
        f"{integrity.cycles} controller cycles, {integrity.truth_cycles} drive cycles, "
        f"{integrity.frames} CAN frames"
    )
    worst = f"{_number(rev.worst_error_m, '.2f', um)} µm at {_number(rev.worst_t_s, '.3f')} s"
    jitter = tm.cycle_jitter
    cycle_jitter = f"{_number(jitter.p99_s, '.1f', us)} / {_number(jitter.max_s, '.1f', us)} µs"
    sync = f"{_number(tm.sync_jitter.p99_s, '.1f', us)} µs ({tm.sync_frames} SYNC frames)"
    load = (
        f"{_number(bus.load_worst, '.1%')} worst-case stuffing, "
        f"{_number(bus.load_nominal, '.1%')} nominal ({bus.time_base} time)"
    )
    return [
        ("outcome", analysis.outcome.text),
        ("file integrity", status),
        ("records", records),
        ("duration", f"{_number(integrity.duration_s, '.3f')} s"),
        ("peak position error", f"{_number(tr.peak_position_error_m, '.2f', um)} µm"),
        ("RMS position error", f"{_number(tr.rms_position_error_m, '.2f', um)} µm"),
        ("peak velocity error", f"{_number(tr.peak_velocity_error_m_per_s, '.3f', mm_s)} mm/s"),
        (f"reversals (±{rev.window_s:g} s)", f"{rev.count}"),
        ("worst position error at a reversal", worst),
        (
            "peak velocity error at the reversals",
            f"{_number(rev.peak_velocity_error_m_per_s, '.3f', mm_s)} mm/s",
        ),
        (f"zero-velocity regions (±{zv.window_s:g} s)", f"{zv.count}{regions}"),
        ("stale feedback cycles", f"{tm.stale_feedback_cycles} (longest {tm.longest_stale_run})"),
        ("missed deadlines", f"{tm.missed_deadlines}"),
        ("cycle jitter p99 / max", cycle_jitter),
        ("SYNC jitter p99", sync),
        ("bus load", load),
    ]


_COMPARISON_HEADER: Final = (
    "recording", "trial", "controller", "compensation", "peak position error [µm]",
    "RMS position error [µm]", "peak velocity error [mm/s]", "reversal position error [µm]",
    "reversal velocity error [mm/s]",
)  # fmt: skip


def _comparison_cells(stem: str, row: ComparisonRow) -> tuple[str, ...]:
    um, mm_s = style.MICROMETRES, style.MM_PER_S
    return (
        stem,
        row.trial
        + (" (truncated)" if row.truncated else "")
        + ("" if row.outcome == "completed" else f" ({row.outcome})"),
        row.controller,
        compensation_label(row),
        _number(row.peak_position_error_m, ".1f", um),
        _number(row.rms_position_error_m, ".1f", um),
        _number(row.peak_velocity_error_m_per_s, ".2f", mm_s),
        _number(row.reversal_position_error_m, ".1f", um),
        _number(row.reversal_velocity_error_m_per_s, ".2f", mm_s),
    )


def _reproduction_html(group: Group) -> Iterator[str]:
    rep = group.reproduction
    if rep is None:
        return
    yield f"<h3>hil reproduce {escape(rep.matrix.name)}: beside {escape(rep.matrix.source)}</h3>"
    yield f"<pre>{escape(rep.table)}</pre>"
    if rep.missing:
        yield (
            f"<p>The document's statements are judged on every row: {rep.missing} of "
            f"{len(rep.results)} rows have no recording in this folder.</p>"
        )
    yield "<ul>"
    for check in rep.checks:
        mark, cls = ("holds", "holds") if check.holds else ("FAILS", "fails")
        yield f'<li><span class="{cls}">{mark}</span> {escape(check.statement)}</li>'
    yield "</ul>"


def _group_html(group: Group, anchor: str) -> Iterator[str]:
    yield f'<h2 id="{anchor}">{escape(group.title)}</h2>'
    stems = unique_stems(group.series, reserved=(OVERLAY,))
    yield from _reproduction_html(group)
    if len(group.series) > 1:
        yield "<h3>comparison</h3>"
        rows = [
            _comparison_cells(stem, comparison_row(s.recording, s.analysis))
            for s, stem in zip(group.series, stems, strict=True)
        ]
        yield _table(_COMPARISON_HEADER, rows, numeric=4)
        yield from _figures(overlay_figures(group.series))
    for index, (series, stem) in enumerate(zip(group.series, stems, strict=True)):
        yield f'<h3 id="{anchor}-{index}">{escape(series.label)}</h3>'
        yield f"<p><code>{escape(str(series.recording.path))}</code></p>"
        if series.recording.truncated:
            yield f'<p class="warning">{escape(series.recording.problem)}</p>'
        yield "<h4>trial settings</h4>"
        yield _table(("setting", "value"), settings_rows(series))
        yield "<h4>metrics</h4>"
        yield _table(("metric", "value"), metrics_rows(series.analysis), numeric=1)
        yield from _figures(recording_figures(series, stem))


def report_page(groups: Sequence[Group], title: str = "friction-hil-bench report") -> str:
    """The HTML page of ``groups``."""
    count = sum(len(g.series) for g in groups)
    made = time.strftime("%Y-%m-%d %H:%M")
    body = [
        f"<h1>{escape(title)}</h1>",
        f"<p>{count} recording{'s' if count != 1 else ''}, made by hil {escape(__version__)} "
        f"on {escape(made)}.</p>",
        "<ul>",
        *(f'<li><a href="#g{i}">{escape(g.title)}</a></li>' for i, g in enumerate(groups)),
        "</ul>",
    ]
    for i, group in enumerate(groups):
        body.extend(_group_html(group, f"g{i}"))
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )
