"""Sweep plots: a line over one axis, a heat map over two, a histogram over seeds alone; the
files are read back and must be images of the set size with data in the plot area."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib import image

from hil.sweep.plot import DEFAULT_METRIC, metric_label, plot_results
from kernel.errors import ConfigError

_C = "compensator.gms.attraction"
WIDTH, HEIGHT = 700, 450  # 7 x 4.5 in at 100 dpi


def _row(error_m: float | None, seed: int, **values: Any) -> dict[str, Any]:
    return {"point": 0, **values, "seed": seed, "status": "ok", DEFAULT_METRIC: error_m}


def _check_image(path: Path, data: float, spread: float = 0.05) -> None:
    """The image is of the set size, and its plot area varies (``spread``: standard deviation
    of the grey level) and carries data: at least a fraction ``data`` of coloured pixels (the
    frame, text and grid are grey)."""
    pixels = image.imread(str(path))
    assert pixels.shape[:2] == (HEIGHT, WIDTH)
    area = pixels[int(0.15 * HEIGHT) : int(0.85 * HEIGHT), int(0.15 * WIDTH) : int(0.8 * WIDTH)]
    rgb = area[..., :3]
    assert rgb.mean(axis=2).std() > spread
    coloured = (rgb.max(axis=2) - rgb.min(axis=2)) > 0.05
    assert coloured.mean() > data, coloured.mean()


def test_one_axis_is_a_line_of_the_median_with_its_band(tmp_path: Path) -> None:
    rows = [
        _row(20e-6 + 1e-5 * math.log10(c / 1e3) + 1e-6 * s, s, duration=2.0, **{_C: c})
        for c in (1e3, 3e3, 1e4, 3e4, 1e5)
        for s in range(1, 6)
    ]
    rows.append({**rows[0], "status": "error", DEFAULT_METRIC: None})  # skipped
    files = plot_results(rows, [_C, "duration"], DEFAULT_METRIC, tmp_path, name="gms")
    assert files == [tmp_path / "gms.tracking.peak_position_error_m.line.png"]
    _check_image(files[0], data=0.1)  # the band


def test_two_axes_are_a_heat_map_and_lines(tmp_path: Path) -> None:
    rows = [
        _row(1e-6 * (a * 10 + v * 100) + 1e-7 * s, s, a=a, v=v)
        for a in (1, 2, 3, 4)
        for v in (0.05, 0.1, 0.2)
        for s in (1, 2)
    ]
    files = plot_results(rows, ["a", "v", "seed"], out_dir=tmp_path, name="two")
    assert [f.name for f in files] == [
        "two.tracking.peak_position_error_m.line.png",
        "two.tracking.peak_position_error_m.heatmap.png",
    ]
    _check_image(files[0], data=0.005)  # three lines
    _check_image(files[1], data=0.9)  # cells everywhere


def test_seeds_alone_are_a_histogram(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    rows = [_row(float(30e-6 + 3e-6 * rng.normal()), s, duration=12.0) for s in range(1, 51)]
    (path,) = plot_results(rows, ["duration"], out_dir=tmp_path, fmt="png", name="mc")
    assert path.name == "mc.tracking.peak_position_error_m.hist.png"
    _check_image(path, data=0.2)  # the bars


def test_one_seed_per_value_and_text_values(tmp_path: Path) -> None:
    rows = [
        _row(e, 1, **{"controller.derivative": d}) for d, e in (("tacho", 1e-5), ("position", 3e-5))
    ]
    (path,) = plot_results(rows, ["controller.derivative"], out_dir=tmp_path)
    _check_image(path, data=0.0002, spread=0.01)  # two points


def test_labels_and_refusals(tmp_path: Path) -> None:
    assert metric_label(DEFAULT_METRIC) == ("tracking.peak_position_error [µm]", 1e6)
    assert metric_label("tracking.peak_velocity_error_m_per_s") == (
        "tracking.peak_velocity_error [mm/s]", 1e3,
    )  # fmt: skip
    assert metric_label("integrity.cycles") == ("integrity.cycles", 1.0)
    assert plot_results([], ["a"], out_dir=tmp_path) == []
    failed = [{**_row(None, 1, a=1.0), "status": "error"}]
    assert plot_results(failed, ["a"], out_dir=tmp_path) == []
    with pytest.raises(ConfigError, match="'no_such_metric': a metric column"):
        plot_results([_row(1e-5, 1, a=1.0)], ["a"], "no_such_metric", tmp_path)
