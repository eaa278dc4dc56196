"""``hil plot``: the pictures of real recordings (direct engine, 000's P2P stop with and without
the sinc compensator) read back as files, the numbers they draw, a file cut short, a file that
is no recording; and the circular-test pictures on synthetic circles."""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.lines import Line2D

from hil.analysis.report import analyze
from hil.cli.main import cli
from hil.plots.contour import (
    Circle,
    fit_circle,
    magnification,
    polar_error_figure,
    radial_error,
    xy_path_figure,
)
from hil.plots.errors import error_figure, zoom_figure, zoom_windows
from hil.plots.forces import NO_TRUTH, force_figure
from hil.plots.recording_plots import recording_figures, write_figures
from hil.plots.series import read_series, recording_series
from hil.recording.reader import LOG_TIME, Recording, Table, TopicBuilder, read_recording
from hil.recording.schemas import CYCLE_TOPIC, FRAMES_TOPIC, TOPICS, TRUTH_TOPIC


@pytest.fixture
def recordings(p2p_recordings: list[Path]) -> list[Path]:
    return p2p_recordings


def _assert_carries_data(png: Path) -> None:
    """A picture of plotted curves: not blank, many colours (anti-aliased lines, text)."""
    image = imread(png)
    assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 300, png
    rgb = np.round(image[..., :3] * 255).astype(np.int64).reshape(-1, 3)
    assert float(rgb.std()) > 12.0, png
    colours = np.unique(rgb @ np.array([65536, 256, 1]))
    assert colours.size > 50, png
    assert png.stat().st_size < 400_000, png


def test_plot_writes_each_kind_and_the_overlays_and_names_a_bad_file(
    recordings: list[Path], tmp_path: Path
) -> None:
    bogus = tmp_path / "notes.mcap"
    bogus.write_text("not a recording\n")
    out = tmp_path / "pictures"
    result = CliRunner().invoke(cli, ["plot", *map(str, recordings), str(bogus), "--out", str(out)])
    assert result.exit_code == 1
    errors = result.stderr.strip().splitlines()
    assert len(errors) == 1 and str(bogus) in errors[0] and "MCAP" in errors[0]
    assert "Traceback" not in result.output
    stems = [p.stem for p in recordings]
    expected = {f"{s}.{k}.png" for s in stems for k in ("error", "zoom", "forces")}
    expected |= {"overlay.error.png", "overlay.zoom.png"}
    assert {p.name for p in out.iterdir()} == expected
    for png in out.iterdir():
        _assert_carries_data(png)
    assert bogus.read_text() == "not a recording\n"  # nothing lost


def test_svg_pictures_parse_and_hold_the_curves(recordings: list[Path], tmp_path: Path) -> None:
    series = read_series(recordings[0])
    name, fig = next(recording_figures(series))
    (svg,) = write_figures(iter([(name, fig)]), tmp_path, "svg")
    assert svg.name == f"{recordings[0].stem}.error.svg"
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg")
    curves = [e for e in root.iter() if e.tag.endswith("path") and len(e.get("d", "")) > 2000]
    assert len(curves) >= 2  # the position and the velocity error, not only frames and ticks


def test_the_figures_draw_the_recorded_numbers(recordings: list[Path]) -> None:
    series = read_series(recordings[0])
    (axis,) = series.axes
    assert axis.name == "x" and axis.node_id == 1
    c, truth = axis.cycles, axis.truth
    assert truth is not None and len(truth) == len(c)
    fig = error_figure([(series.label, axis)])
    position, velocity = fig.axes
    np.testing.assert_array_equal(position.lines[0].get_ydata(), c["error"] * 1e6)
    np.testing.assert_array_equal(velocity.lines[0].get_ydata(), c["velocity_error"] * 1e3)
    assert "µm" in position.get_ylabel() and "mm/s" in velocity.get_ylabel()
    # the zoom windows are the analysis' zero-velocity regions, ±0.1 s
    regions = series.analysis.zero_velocity.each
    windows = zoom_windows(axis)
    assert len(windows) == len(regions) == 2
    for window, region in zip(windows, regions, strict=True):
        assert region.start_s is not None and region.end_s is not None
        assert window.start_s == pytest.approx(region.start_s - 0.1)
        assert window.end_s == pytest.approx(region.end_s + 0.1)
        assert region.pattern in window.title
    zoom = zoom_figure([(series.label, axis)])
    assert zoom is not None
    first = zoom.axes[0].lines[0]
    t = np.asarray(first.get_xdata())
    assert t.min() >= windows[0].start_s and t.max() <= windows[0].end_s
    peak = float(np.abs(np.asarray(first.get_ydata())).max())
    assert peak == pytest.approx(regions[0].peak_error_m * 1e6)  # type: ignore[operator]
    forces = force_figure(axis)
    labels = {line.get_label(): line for ax in forces.axes for line in ax.lines}
    np.testing.assert_array_equal(
        labels["plant friction (truth)"].get_ydata(), truth["friction_force"]
    )
    np.testing.assert_array_equal(labels["total commanded"].get_ydata(), c["u_total"])
    np.testing.assert_array_equal(labels["applied (truth)"].get_ydata(), truth["applied_force"])


def test_a_recording_cut_short_is_drawn_from_what_it_holds(
    recordings: list[Path], tmp_path: Path
) -> None:
    whole = read_recording(recordings[0])
    cut = tmp_path / "cut.mcap"
    shutil.copyfile(recordings[0], cut)
    with open(cut, "r+b") as f:
        f.truncate(cut.stat().st_size // 2)
    series = read_series(cut)
    assert series.recording.truncated
    n = len(series.axes[0].cycles)
    assert 0 < n < len(whole.cycles)
    name, fig = next(recording_figures(series))
    assert name == "cut.error"
    assert "[truncated]" in fig.axes[0].get_title()
    assert len(fig.axes[0].lines[0].get_ydata()) == n


def test_without_drive_truth_the_force_picture_says_so(recordings: list[Path]) -> None:
    recording = read_recording(recordings[0])
    no_truth = Recording(
        recording.path, recording.frames, recording.cycles,
        TopicBuilder(recording.path, TOPICS[TRUTH_TOPIC]).table(), recording.metadata, (),
        False, "",
    )  # fmt: skip
    (axis,) = recording_series(no_truth, analyze(no_truth)).axes
    assert axis.truth is None
    fig = force_figure(axis)
    for ax in (fig.axes[0], fig.axes[2]):  # the applied force's and the friction's panels
        assert NO_TRUTH in [t.get_text() for t in ax.texts]


def test_a_recording_from_before_node_id_is_drawn_as_the_trials_node(
    recordings: list[Path],
) -> None:
    """Cycles recorded before they named their drive read back with node_id -1: they are the
    trial's node, whose drive truth they are drawn against, as a recording of today's."""
    recording = read_recording(recordings[0])
    columns = dict(recording.cycles.columns)
    columns["node_id"] = np.full(len(recording.cycles), -1, dtype=columns["node_id"].dtype)
    old = replace(recording, cycles=Table(recording.cycles.topic, columns))
    (axis,) = recording_series(old, analyze(old)).axes
    (today,) = recording_series(recording, analyze(recording)).axes
    assert (axis.name, axis.node_id) == (today.name, today.node_id)
    assert axis.truth is not None and today.truth is not None
    assert len(axis.truth) == len(today.truth) > 0


# -- circular tests on synthetic circles ---------------------------------------------------


def _circle(radius: float, offset: float, n: int = 2000) -> tuple[np.ndarray, ...]:
    """A reference circle about (0.01, -0.02) m and a path ``offset`` [m] outside it."""
    theta = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    cx, cy = 0.01, -0.02
    x_ref, y_ref = cx + radius * np.cos(theta), cy + radius * np.sin(theta)
    x, y = cx + (radius + offset) * np.cos(theta), cy + (radius + offset) * np.sin(theta)
    return theta, x_ref, y_ref, x, y


def test_fit_circle_and_radial_error_on_a_circle() -> None:
    theta, x_ref, y_ref, x, y = _circle(0.03, 5e-6)
    circle = fit_circle(x_ref[:500], y_ref[:500])  # a quarter arc is enough
    assert circle.x == pytest.approx(0.01, abs=1e-12)
    assert circle.y == pytest.approx(-0.02, abs=1e-12)
    assert circle.radius == pytest.approx(0.03, abs=1e-12)
    angle, radial = radial_error(x, y, circle)
    np.testing.assert_allclose(radial, 5e-6, atol=1e-12)
    np.testing.assert_allclose(np.unwrap(angle), theta, atol=1e-9)
    # a centre off by d along x: radial error sqrt((R cos t + d)^2 + (R sin t)^2) - R
    d = 2e-6
    _, shifted = radial_error(x_ref + d, y_ref, circle)
    exact = np.hypot(0.03 * np.cos(theta) + d, 0.03 * np.sin(theta)) - 0.03
    np.testing.assert_allclose(shifted, exact, atol=1e-12)
    with pytest.raises(ValueError, match="line"):
        fit_circle([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0, 3.0])


def test_xy_path_magnifies_the_radial_error_and_polar_shows_it_in_um() -> None:
    _, x_ref, y_ref, x, y = _circle(0.03, 5e-6)
    circle = Circle(0.01, -0.02, 0.03)
    # 0.15 R / 5 µm = 900: the round factor below it is 500
    assert magnification(np.full(3, 5e-6), 0.03) == 500.0
    fig = xy_path_figure(x, y, x_ref, y_ref, circle)
    lines = {line.get_label(): line for line in fig.axes[0].lines}
    mx, my = lines["measured"].get_xdata(), lines["measured"].get_ydata()
    shown = np.hypot(np.asarray(mx) - 10.0, np.asarray(my) + 20.0)  # mm from the centre
    np.testing.assert_allclose(shown, (0.03 + 500 * 5e-6) * 1e3, rtol=1e-12)
    rx, ry = lines["reference"].get_xdata(), lines["reference"].get_ydata()
    np.testing.assert_allclose(np.hypot(np.asarray(rx) - 10.0, np.asarray(ry) + 20.0), 30.0)
    assert "x500" in fig.axes[0].get_title()
    polar = polar_error_figure(x, y, circle)
    np.testing.assert_allclose(polar.axes[0].lines[1].get_ydata(), 5.0, rtol=1e-6)


def _two_axis_recording(path: Path) -> Recording:
    """A two-axis circle (X = cosine, Y = sine, 30 mm) recorded as two controllers' cycles
    with a ``node_id`` column, the measured path 4 µm outside the reference."""
    preset = (Path(__file__).parents[1] / "drive_emulator/presets/xy-stage.toml").read_text()
    theta = np.linspace(0.0, 2.0 * math.pi, 800)
    t = theta / theta[-1] * 4.0
    ref = {1: 0.03 * np.cos(theta), 2: 0.03 * np.sin(theta)}
    measured = {1: 0.030004 * np.cos(theta), 2: 0.030004 * np.sin(theta)}
    speed = {1: -0.03 * np.sin(theta) * theta[-1] / 4.0, 2: 0.03 * np.cos(theta) * theta[-1] / 4.0}
    columns: dict[str, list[np.ndarray]] = {}
    for node in (1, 2):
        n = t.size
        values = {
            LOG_TIME: (t * 1e9).astype(np.int64), "cycle": np.arange(n), "t": t,
            "ref_position": ref[node], "ref_velocity": speed[node],
            "ref_acceleration": np.zeros(n), "pattern": np.full(n, ""),
            "position": measured[node], "velocity": speed[node],
            "error": ref[node] - measured[node], "velocity_error": np.zeros(n),
            "u_inertia": np.zeros(n), "u_friction": np.sign(speed[node]), "u_feedback": np.zeros(n),
            "u_extra": np.zeros(n), "u_total": np.sign(speed[node]), "u_sent": np.zeros(n),
            "fresh": np.ones(n, dtype=bool), "slack": np.full(n, np.nan),
            "node_id": np.full(n, node),
        }  # fmt: skip
        for name, column in values.items():
            columns.setdefault(name, []).append(column)
    cycles = Table(CYCLE_TOPIC, {k: np.concatenate(v) for k, v in columns.items()})
    empty = {
        topic: TopicBuilder(path, TOPICS[topic]).table() for topic in (FRAMES_TOPIC, TRUTH_TOPIC)
    }
    metadata = {
        "trial": {
            "name": "xy-circle",
            "rate_hz": "200.0",
            "mode": "lockstep",
            "resolved": '{"node_id": 1}',
        },
        "plant": {"preset": "xy-stage", "preset_toml": preset},
    }
    return Recording(path, empty[FRAMES_TOPIC], cycles, empty[TRUTH_TOPIC], metadata, (), False, "")


def test_a_two_axis_recording_gets_per_axis_pictures_and_the_circle(tmp_path: Path) -> None:
    recording = _two_axis_recording(tmp_path / "circle.mcap")
    series = recording_series(recording, analyze(recording))
    assert [(a.name, a.node_id) for a in series.axes] == [("x", 1), ("y", 2)]
    named = dict(recording_figures(series))
    assert set(named) == {
        "circle.x.error", "circle.x.zoom", "circle.x.forces",
        "circle.y.error", "circle.y.zoom", "circle.y.forces", "circle.xy", "circle.polar",
    }  # fmt: skip
    polar = named["circle.polar"].axes[0]
    np.testing.assert_allclose(polar.lines[1].get_ydata(), 4.0, rtol=1e-6)  # µm outside
    # the reversals of each axis: X at 180 degrees (it starts at rest at 0), Y at 90 and 270
    assert [len(a.reversals) for a in series.axes] == [1, 2]


def _visible_pixels(fig: Figure, ax: Axes, line: Line2D) -> int:
    """Pixels of ``ax`` (its inside, not its legend outside) within a small distance of the
    colour of ``line`` (on white, with its alpha) in the rendered figure: what of a curve is
    not covered by another."""
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[..., :3].astype(np.float64)
    box = ax.get_window_extent()
    height = rgb.shape[0]
    inside = rgb[
        int(height - box.y1) + 2 : int(height - box.y0) - 2, int(box.x0) + 2 : int(box.x1) - 2
    ]
    alpha = line.get_alpha()
    alpha = 1.0 if alpha is None else alpha
    target = (alpha * np.asarray(to_rgb(line.get_color())) + 1.0 - alpha) * 255.0
    return int((np.linalg.norm(inside - target, axis=-1) < 30.0).sum())


def test_the_force_terms_add_up_to_the_total_and_none_is_hidden(recordings: list[Path]) -> None:
    """000's P2P with the sinc compensator: PTC feedforward, sinc friction compensation, PID
    feedback and the DOB (an extra term): the terms drawn are the recorded ones, they add up
    to the drawn total, more than half of each command's curve shows among the others, and a
    truth is drawn beneath the command it is compared with, wide enough to show beside it."""
    sinc = next(p for p in recordings if p.stem.endswith("sinc"))
    series = read_series(sinc)
    (axis,) = series.axes
    named = dict(recording_figures(series))
    fig = named[f"{sinc.stem}.forces"]
    total_ax, terms_ax, friction_ax = fig.axes[:3]
    fig.tight_layout()  # as saved
    terms = {line.get_label(): line for line in terms_ax.lines}
    assert set(terms) == {
        "PTC feedforward (nominal plant's inverse)", "friction compensation", "feedback",
        "extra terms (disturbance observer)",
    }  # fmt: skip
    c = axis.cycles
    assert float(np.abs(c["u_extra"]).max()) > 10.0  # the DOB acts
    np.testing.assert_array_equal(
        terms["extra terms (disturbance observer)"].get_ydata(), c["u_extra"]
    )
    (total,) = [line for line in total_ax.lines if line.get_label() == "total commanded"]
    drawn_sum = np.sum([np.asarray(line.get_ydata()) for line in terms.values()], axis=0)
    np.testing.assert_allclose(drawn_sum, total.get_ydata(), rtol=1e-12, atol=1e-9)
    for ax in (total_ax, terms_ax, friction_ax):
        commands = [line for line in ax.lines if "(truth)" not in str(line.get_label())]
        for line in commands:
            shown = _visible_pixels(fig, ax, line)
            others = [other for other in ax.lines if other is not line]
            for other in others:
                other.set_visible(False)
            alone = _visible_pixels(fig, ax, line)
            for other in others:
                other.set_visible(True)
            assert alone > 50 and shown > 0.5 * alone, (line.get_label(), shown, alone)
        for truth in set(ax.lines) - set(commands):  # beneath, and wide enough to show beside
            assert all(truth.get_linewidth() >= 2.5 * line.get_linewidth() for line in commands)
            assert ax.lines.index(truth) == 0


def test_the_overlay_zoom_has_one_axes_per_window_and_a_figure_legend(
    recordings: list[Path],
) -> None:
    """No cell of axes is spent on the legend (with four windows it took a second row of
    empty axes): one axes per window, the legend of the figure naming every run."""
    runs = [(s.label, s.axes[0]) for s in map(read_series, recordings)]
    fig = zoom_figure(runs)
    assert fig is not None
    windows = zoom_windows(runs[0][1])
    assert len(fig.axes) == len(windows) and all(len(ax.lines) >= len(runs) for ax in fig.axes)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [label for label, _ in runs]


def test_picture_stems_are_unique_and_leave_the_overlays_name_free() -> None:
    """Two a.mcap from two folders beside an a-2.mcap, and an overlay.mcap: no picture of
    one recording is written over another's or over the overlays."""
    from types import SimpleNamespace

    from hil.plots.recording_plots import OVERLAY
    from hil.plots.series import unique_stems

    series = [SimpleNamespace(stem=s) for s in ("a", "a", "a-2", "overlay", "b")]
    stems = unique_stems(series, reserved=(OVERLAY,))  # type: ignore[arg-type]
    assert stems == ["a", "a-2", "a-2-2", "overlay-2", "b"]
    assert len(set(stems)) == len(stems) and OVERLAY not in stems
