"""build_reference: the three kinds, defaults, relative CSV paths and keyed errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.reference import CsvReference, ReversalTrajectory, SineReference, build_reference
from kernel.errors import ConfigError

SRC = "trial.toml"


def test_kinds_and_defaults(tmp_path: Path) -> None:
    rev = build_reference("reversal", {}, SRC)
    assert isinstance(rev, ReversalTrajectory) and rev.duration == pytest.approx(12.0)
    rev1 = build_reference("reversal", {"cycles": 1.0, "stroke": 0.3}, SRC)
    assert isinstance(rev1, ReversalTrajectory) and rev1.cycles == 1 and rev1.stroke == 0.3
    sine = build_reference("sine", {"amplitude": 0.01, "peak_velocity": 1 / 60, "cycles": 3}, SRC)
    assert isinstance(sine, SineReference) and sine.duration == pytest.approx(3 * sine.period)
    (tmp_path / "profile.csv").write_text("0,0\n1,0.1\n2,0.2\n3,0.1\n")
    csv = build_reference("csv", {"path": "profile.csv", "ends": "natural"}, SRC, tmp_path)
    assert isinstance(csv, CsvReference) and csv.duration == 3.0 and csv.ends == "natural"


@pytest.mark.parametrize(
    "kind, params, key, fragment",
    [
        ("reversal", {"speed": 0.1}, "speed", "not a parameter of 'reversal'"),
        ("reversal", {"peak_velocity": -0.1}, "peak_velocity", "(0, inf) m/s"),
        ("reversal", {"cycles": 1.5}, "cycles", "an integer in [1, inf)"),
        ("reversal", {"stroke": 0.01}, "stroke", ">= peak_velocity^2/acceleration"),
        ("sine", {"amplitude": 0.01, "cycles": 1}, "peak_velocity", "required"),
        ("sine", {"amplitude": 0.01, "peak_velocity": 0.1}, "cycles", "exactly one"),
        ("sine", {"amplitude": 0, "peak_velocity": 0.1, "cycles": 1}, "amplitude", "(0, inf) m"),
        ("sine", {"amplitude": "1", "peak_velocity": 0.1, "cycles": 1}, "amplitude", "got '1'"),
        ("csv", {}, "path", "required"),
        ("csv", {"path": 3}, "path", "a CSV file name"),
        ("csv", {"path": "x.csv", "ends": "periodic"}, "ends", "one of clamped, natural"),
        ("spiral", {}, "kind", "one of reversal, sine, csv"),
    ],
)
def test_bad_tables(kind: str, params: dict[str, object], key: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as info:
        build_reference(kind, params, SRC)
    err = info.value
    assert (err.source, err.key) == (SRC, key)
    assert fragment in err.expected
    assert "\n" not in str(err)


def test_csv_errors_name_the_csv_file(tmp_path: Path) -> None:
    (tmp_path / "short.csv").write_text("0,0\n1,1\n")
    with pytest.raises(ConfigError) as info:
        build_reference("csv", {"path": "short.csv"}, SRC, tmp_path)
    assert info.value.source == str(tmp_path / "short.csv")
    assert info.value.key == "row 3"
