"""build_reference: the five kinds, defaults, relative CSV paths and keyed errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.reference import (
    CsvReference,
    IrregularReference,
    ReversalTrajectory,
    SineReference,
    StopsReference,
    build_reference,
)
from kernel.errors import ConfigError

SRC = "trial.toml"
STOPS = {"peak_velocity": 0.01, "acceleration": 1.0}
IRREGULAR = {"duration": 10.0, **STOPS}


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


def test_stops_and_irregular_defaults() -> None:
    stops = build_reference("stops", {"peak_velocity": 1 / 60, "acceleration": 0.5}, SRC)
    assert isinstance(stops, StopsReference)
    assert (stops.direction, stops.dwell, stops.stops, stops.offset) == ("positive", 0.0, 1, 0.0)
    assert stops.run_distance == pytest.approx(0.01)
    table = {
        "peak_velocity": 0.02,
        "acceleration": 1,
        "direction": "negative",
        "cruise": 0.1,
        "dwell": 0.25,
        "stops": 3.0,
        "offset": 0.01,
    }
    n2n = build_reference("stops", table, SRC)
    assert isinstance(n2n, StopsReference) and n2n.direction == "negative"
    assert (n2n.cruise, n2n.dwell, n2n.stops) == (0.1, 0.25, 3)
    assert n2n.end_position == pytest.approx(0.01 - 4 * (2 * 0.02**2 + 0.02 * 0.1))
    params = {"duration": 5, "peak_velocity": 1 / 60, "acceleration": 0.5}
    irregular = build_reference("irregular", params, SRC)
    assert isinstance(irregular, IrregularReference) and irregular.duration == 5.0
    assert (irregular.seed, irregular.min_hold, irregular.max_hold) == (0, 0.05, 0.5)
    seeded = build_reference("irregular", {**params, "seed": 9, "min_hold": 0, "offset": 1}, SRC)
    assert isinstance(seeded, IrregularReference) and seeded.seed == 9
    assert seeded.segments[0].position == 1.0 and seeded.segments != irregular.segments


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
        ("stops", {"acceleration": 1.0}, "peak_velocity", "required"),
        ("stops", {"peak_velocity": 0.01}, "acceleration", "required"),
        ("stops", {**STOPS, "dwel": 0.1}, "dwel", "not a parameter of 'stops'"),
        ("stops", {**STOPS, "direction": "up"}, "direction", "one of positive, negative"),
        ("stops", {**STOPS, "direction": 1}, "direction", "got 1"),
        ("stops", {**STOPS, "cruise": -1.0}, "cruise", "[0, inf) s"),
        ("stops", {**STOPS, "dwell": "1"}, "dwell", "got '1'"),
        ("stops", {**STOPS, "dwell": -0.1}, "dwell", "[0, inf) s"),
        ("stops", {**STOPS, "stops": 0}, "stops", "an integer in [1, inf)"),
        ("stops", {**STOPS, "stops": 1.5}, "stops", "an integer in [1, inf)"),
        ("stops", {**STOPS, "peak_velocity": 0.0}, "peak_velocity", "(0, inf) m/s"),
        ("stops", {**STOPS, "acceleration": -1}, "acceleration", "(0, inf) m/s^2"),
        ("stops", {**STOPS, "offset": float("nan")}, "offset", "m"),
        ("irregular", {**STOPS}, "duration", "required"),
        ("irregular", {"duration": 10.0, "acceleration": 1.0}, "peak_velocity", "required"),
        ("irregular", {"duration": 10.0, "peak_velocity": 0.01}, "acceleration", "required"),
        ("irregular", {**IRREGULAR, "seeds": 1}, "seeds", "not a parameter of 'irregular'"),
        ("irregular", {**IRREGULAR, "seed": -1}, "seed", "an integer in [0, inf)"),
        ("irregular", {**IRREGULAR, "seed": "a"}, "seed", "an integer"),
        ("irregular", {**IRREGULAR, "min_hold": -1.0}, "min_hold", "[0, inf) s"),
        ("irregular", {**IRREGULAR, "max_hold": 0.0}, "max_hold", "(0, inf) s"),
        ("irregular", {**IRREGULAR, "min_hold": 0.2, "max_hold": 0.1}, "max_hold", ">= min_hold"),
        ("irregular", {**IRREGULAR, "offset": True}, "offset", "got True"),
        ("irregular", {**IRREGULAR, "duration": 1.0}, "duration", ">= 22 peak_velocity"),
        ("irregular", {**IRREGULAR, "peak_velocity": 0}, "peak_velocity", "(0, inf) m/s"),
        ("irregular", {**IRREGULAR, "acceleration": 0}, "acceleration", "(0, inf) m/s^2"),
        ("spiral", {}, "kind", "one of reversal, sine, csv, stops, irregular"),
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
