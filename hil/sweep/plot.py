"""Plots of a sweep's results, to files (matplotlib's Agg canvas; no window, no pyplot state).

Of one metric, over the swept axes that take more than one value (``seed`` is never an axis;
its spread is shown): no axis (Monte Carlo over seeds) gives a histogram; one axis a line of the
median over the seeds with the 5-95 % band (points if each value has one row), one line per
value of a second axis if there is one; two axes also a heat map of the median (more axes:
the median over them too). Lengths are shown in µm, velocities in mm/s (the labels say so);
only rows with status ok and a value of the metric count.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from hil.plots import style
from hil.sweep.spec import Sweep
from kernel.errors import ConfigError

__all__ = ["DEFAULT_METRIC", "metric_label", "plot_results", "plot_sweep"]

DEFAULT_METRIC = "tracking.peak_position_error_m"
_UNITS = (("_m_per_s", "mm/s", 1e3), ("_m", "µm", 1e6), ("_s", "s", 1.0), ("_hz", "Hz", 1.0))
Shown = Sequence[tuple[Mapping[str, Any], float]]
"""Rows with the metric's value in the unit shown."""


def metric_label(metric: str) -> tuple[str, float]:
    """The axis label of ``metric`` (``tracking.peak_position_error [µm]``) and the factor
    from its SI value to the unit shown."""
    for suffix, unit, scale in _UNITS:
        if metric.endswith(suffix):
            return f"{metric[: -len(suffix)]} [{unit}]", scale
    return metric, 1.0


def plot_sweep(
    rows: Sequence[Mapping[str, Any]],
    sweep: Sweep,
    metric: str = DEFAULT_METRIC,
    out_dir: Path = Path("."),
    fmt: str = "png",
) -> list[Path]:
    """:func:`plot_results` over the sweep's grid axes, titled with its name."""
    keys = [a.key for a in sweep.grid]
    return plot_results(rows, keys, metric, out_dir, fmt, name=sweep.name)


def plot_results(
    rows: Sequence[Mapping[str, Any]],
    sweep_keys: Sequence[str],
    metric: str = DEFAULT_METRIC,
    out_dir: Path = Path("."),
    fmt: str = "png",
    *,
    name: str = "sweep",
) -> list[Path]:
    """Plot ``metric`` of results ``rows`` over the axes ``sweep_keys`` (the grid's keys: not
    the random ones; ``seed`` is ignored) into ``out_dir`` as ``NAME.METRIC.KIND.FMT`` (KIND:
    ``hist``, ``line``, ``heatmap``). Returns the files written (none without a row to plot).

    :raises ConfigError: ``metric`` is not a column of the rows.
    """
    if rows and metric not in rows[0]:
        numeric = [k for k, v in rows[0].items() if isinstance(v, float)]
        raise ConfigError("results", metric, f"a metric column; e.g. {', '.join(numeric[:8])}")
    label, scale = metric_label(metric)
    ok = [r for r in rows if r.get("status") == "ok" and _number(r.get(metric))]
    if not ok:
        return []
    axes = [k for k in sweep_keys if k != "seed" and len(_levels(ok, k)) > 1]
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = out_dir / f"{name}.{metric}"
    shown = [(r, float(r[metric]) * scale) for r in ok]
    if not axes:
        return [_save(_histogram(shown, label, name), stem, "hist", fmt)]
    files = [_save(_lines(shown, axes, label, name), stem, "line", fmt)]
    if len(axes) >= 2:
        files.append(_save(_heatmap(shown, axes, label, name), stem, "heatmap", fmt))
    return files


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value)


def _levels(rows: Sequence[Mapping[str, Any]], key: str) -> list[Any]:
    """The distinct values of ``key``: sorted if numbers, else in the rows' order."""
    seen = list(dict.fromkeys(r.get(key) for r in rows))
    return sorted(seen) if all(_number(v) for v in seen) else seen


def _text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _figure() -> tuple[Figure, Axes]:
    return style.figure()


def _save(figure: Figure, stem: Path, kind: str, fmt: str) -> Path:
    return style.save(figure, stem.with_name(f"{stem.name}.{kind}.{fmt}"), fmt)


def _spread(samples: Sequence[float]) -> tuple[float, float, float]:
    """Median, 5th and 95th percentile."""
    p5, median, p95 = np.percentile(samples, [5.0, 50.0, 95.0])
    return float(median), float(p5), float(p95)


def _histogram(shown: Shown, label: str, name: str) -> Figure:
    samples = [value for _, value in shown]
    median, p5, p95 = _spread(samples)
    figure, ax = _figure()
    ax.hist(samples, bins=min(30, max(5, len(samples) // 3)), color="tab:blue", alpha=0.8)
    for x, line_style in ((median, "-"), (p5, "--"), (p95, "--")):
        ax.axvline(x, color="black", linestyle=line_style, linewidth=1.0)
    ax.set_xlabel(label)
    ax.set_ylabel("points")
    ax.set_title(
        f"{name}: {len(samples)} points, median {median:.3g}, 5-95 % [{p5:.3g}, {p95:.3g}]"
    )
    return figure


def _lines(shown: Shown, axes: Sequence[str], label: str, name: str) -> Figure:
    x_key = axes[0]
    xs = _levels([r for r, _ in shown], x_key)
    numeric = all(_number(x) for x in xs)
    positions = [float(x) for x in xs] if numeric else list(range(len(xs)))
    groups = _levels([r for r, _ in shown], axes[1]) if len(axes) > 1 else [None]
    figure, ax = _figure()
    single = True
    for group in groups:
        mine = [(r, v) for r, v in shown if group is None or r[axes[1]] == group]
        stats = []
        for x, position in zip(xs, positions, strict=True):
            samples = [v for r, v in mine if r[x_key] == x]
            if samples:
                stats.append((position, *_spread(samples)))
                single = single and len(samples) == 1
        at, median, p5, p95 = (list(c) for c in zip(*stats, strict=True))
        tag = None if group is None else f"{axes[1]} = {_text(group)}"
        style = "o" if single else "o-"
        (line,) = ax.plot(at, median, style, label=tag)
        if not single:
            ax.fill_between(at, p5, p95, color=line.get_color(), alpha=0.2)
    if numeric and min(positions) > 0.0 and max(positions) >= 100.0 * min(positions):
        ax.set_xscale("log")
    if not numeric:
        ax.set_xticks(positions, [_text(x) for x in xs])
        ax.set_xlim(-0.5, len(xs) - 0.5)
    if len(groups) > 1:
        ax.legend(fontsize="small")
    ax.set_xlabel(x_key)
    ax.set_ylabel(label)
    over = "one row each" if single else "median and 5-95 % over seeds"
    rest = f", median over {', '.join(axes[2:])}" if len(axes) > 2 else ""
    ax.set_title(f"{name}: {over}{rest}", fontsize="medium")
    ax.grid(True, alpha=0.3)
    return figure


def _heatmap(shown: Shown, axes: Sequence[str], label: str, name: str) -> Figure:
    x_key, y_key = axes[0], axes[1]
    rows = [r for r, _ in shown]
    xs, ys = _levels(rows, x_key), _levels(rows, y_key)
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            samples = [v for r, v in shown if r[x_key] == x and r[y_key] == y]
            if samples:
                grid[i, j] = float(np.median(samples))
    figure, ax = _figure()
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    figure.colorbar(image, ax=ax, label=label)
    if grid.size <= 144:
        for (i, j), value in np.ndenumerate(grid):
            if np.isfinite(value):
                ax.text(j, i, f"{value:.3g}", ha="center", va="center", color="white",
                        fontsize="small")  # fmt: skip
    ax.set_xticks(range(len(xs)), [_text(x) for x in xs])
    ax.set_yticks(range(len(ys)), [_text(y) for y in ys])
    ax.set_xlabel(x_key)
    ax.set_ylabel(y_key)
    rest = f" and {', '.join(axes[2:])}" if len(axes) > 2 else ""
    ax.set_title(f"{name}: median over seeds{rest}", fontsize="medium")
    return figure
