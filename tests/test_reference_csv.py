"""CsvReference: spline round trips through a file, and one-line errors naming file and row."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from hil.reference import CsvReference, read_profile
from kernel.errors import ConfigError

T_END = 2.0


def write(path: Path, times: np.ndarray, positions: np.ndarray, header: bool = True) -> Path:
    lines = ["time,position"] if header else []
    lines += [f"{t!r},{x!r}" for t, x in zip(times.tolist(), positions.tolist(), strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_clamped_round_trip_of_a_profile_that_starts_and_ends_at_rest(tmp_path: Path) -> None:
    w = 2 * math.pi / T_END
    times = np.linspace(0.0, T_END, 201)
    path = write(tmp_path / "cosine.csv", times, 0.01 * (1 - np.cos(w * times)))
    ref = CsvReference(path)
    assert ref.duration == T_END and ref.ends == "clamped"
    for t in times[::7]:
        assert ref.sample(float(t)).position == pytest.approx(
            0.01 * (1 - math.cos(w * t)), abs=1e-15
        )
    for t in np.linspace(0.0, T_END, 333):
        s = ref.sample(float(t))
        assert s.position == pytest.approx(0.01 * (1 - math.cos(w * t)), abs=1e-9)
        assert s.velocity == pytest.approx(0.01 * w * math.sin(w * t), abs=1e-6)
        assert s.acceleration == pytest.approx(0.01 * w * w * math.cos(w * t), abs=2e-3)
    assert ref.sample(0.0).velocity == 0.0 and ref.sample(T_END).velocity == pytest.approx(0.0)


def test_natural_round_trip_without_header_and_shifted_time(tmp_path: Path) -> None:
    w = math.pi / T_END  # sin(w t) has zero curvature at both ends: natural ends fit it
    times = np.linspace(0.0, T_END, 101)
    path = write(tmp_path / "sine.csv", times + 5.0, 0.02 * np.sin(w * times), header=False)
    ref = CsvReference(path, ends="natural")
    assert ref.duration == pytest.approx(T_END)
    for t in np.linspace(0.0, T_END, 77):
        s = ref.sample(float(t))
        assert s.position == pytest.approx(0.02 * math.sin(w * t), abs=1e-8)
        assert s.velocity == pytest.approx(0.02 * w * math.cos(w * t), abs=1e-6)
        assert s.acceleration == pytest.approx(-0.02 * w * w * math.sin(w * t), abs=1e-4)


def test_fast_evaluation_equals_scipys_spline(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    times = np.cumsum(rng.uniform(0.01, 0.1, 40))
    positions = rng.normal(0.0, 0.01, 40)
    ref = CsvReference(write(tmp_path / "random.csv", times, positions))
    spline = CubicSpline(times - times[0], positions, bc_type="clamped")
    t = np.linspace(0.0, ref.duration, 500)
    got = np.array([[s.position, s.velocity, s.acceleration] for s in map(ref.sample, t)])
    want = np.stack([spline(t), spline(t, 1), spline(t, 2)], axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    assert ref.sample(-1.0).position == positions[0]
    assert ref.sample(ref.duration + 1.0).position == positions[-1]
    # linear on each interval: the largest |a| is at a knot, and the spline's knots are these
    knots = np.abs(spline(times - times[0], 2))
    assert ref.largest_acceleration(1e-3) == pytest.approx(knots.max(), rel=1e-9)
    assert ref.largest_acceleration(1e-3) >= np.abs(want[:, 2]).max()


def test_header_spacing_blank_lines_and_bom(tmp_path: Path) -> None:
    path = tmp_path / "loose.csv"
    path.write_text("\ufeff Time , Position \n0, 0\n\n0.1, 0.001\n0.2,0.002\n 0.3 ,0.003\n\n")
    assert read_profile(path) == ([0.0, 0.1, 0.2, 0.3], [0.0, 0.001, 0.002, 0.003])


GOOD = "time,position\n0,0\n0.1,0.001\n0.2,0.002\n0.3,0.003\n"


@pytest.mark.parametrize(
    "text, row, fragment",
    [
        ("time,position\n0,0\n0.1,0.001\n0.2,0.002\n", "row 5", "at least 4 data rows"),
        ("", "row 1", "at least 4 data rows"),
        (GOOD.replace("0.2,", "0.1,"), "row 4", "strictly greater than 0.1 s"),
        (GOOD.replace("0.2,", "0.05,"), "row 4", "strictly greater than 0.1 s"),
        (GOOD.replace("0.1,0.001", "0.1,nan"), "row 3", "finite number for position"),
        (GOOD.replace("0.1,0.001", "inf,0.001"), "row 3", "finite number for time"),
        (GOOD.replace("0.1,0.001", "0.1,abc"), "row 3", "a number for position [m], got 'abc'"),
        (GOOD.replace("0.1,0.001", "0.1"), "row 3", "2 columns"),
        (GOOD.replace("0.1,0.001", "0.1,0.001,7"), "row 3", "2 columns"),
        (GOOD.replace("time,position", "t,x"), "row 1", "the header 'time,position'"),
        (GOOD.replace("time,position", "time,position,velocity"), "row 1", "2 columns"),
        (GOOD + "time,position\n", "row 6", "a number for time"),
    ],
)
def test_bad_files_give_one_line_errors_naming_file_and_row(
    tmp_path: Path, text: str, row: str, fragment: str
) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        CsvReference(path)
    err = info.value
    message = str(err)
    assert "\n" not in message
    assert err.source == str(path) and message.startswith(f"{path}: '{row}': ")
    assert err.key == row
    assert fragment in err.expected


def test_missing_file_and_bad_ends(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        CsvReference(tmp_path / "absent.csv")
    assert info.value.key == "file" and "absent.csv" in str(info.value)
    path = tmp_path / "good.csv"
    path.write_text(GOOD)
    with pytest.raises(ConfigError) as info:
        CsvReference(path, ends="periodic")  # type: ignore[arg-type]
    assert info.value.key == "ends"
