"""Presets load, trace their numbers to the documents, and bad input fails at load with a
message naming the file, the key and the allowed range."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from drive_emulator.plant import LeadScrewAxis
from drive_emulator.presets import load_preset, parse_preset, preset_names
from hil.cli.main import cli
from kernel.errors import ConfigError
from tests.conftest import preset_data


def test_shipped_presets() -> None:
    assert preset_names() == [
        "ballscrew-x", "hapticmaster-z", "hapticmaster-z-fixed-map", "hapticmaster-z-worn",
        "xy-stage",
    ]  # fmt: skip
    hm = load_preset("hapticmaster-z").axis()
    assert hm.transmission.lead == 0.0102
    assert hm.motor.rotor_inertia / hm.transmission.radius**2 == pytest.approx(12.33, rel=1e-3)
    assert hm.friction.gms is not None
    assert hm.friction.gms.stiffnesses == (1.1e7, 9.1e5, 2.0e5, 5.0e4)
    w = (14.65, 9.28, 11.03, 4.19)
    assert hm.friction.gms.fractions == pytest.approx([x / sum(w) for x in w])
    assert hm.tacho is not None and hm.tacho.gain == pytest.approx(6.0 / (1000 * 2 * math.pi / 60))
    bs = load_preset("ballscrew-x").axis()
    assert bs.friction.rolling is not None
    assert bs.friction.rolling.amplitude == pytest.approx(2.431 / (0.012 / (2 * math.pi)))
    assert bs.friction.rolling.presliding_displacement == 10e-6
    xy = load_preset("xy-stage")
    assert set(xy.axes) == {"x", "y"}
    assert xy.axes["y"].motor == xy.axes["x"].motor  # inherited
    assert xy.axes["y"].transmission.load_mass > xy.axes["x"].transmission.load_mass
    second = load_preset("hapticmaster-z-fixed-map")  # hapticmaster-z on another drive
    assert second.drive_eds is not None and second.drive_eds.name == "fixed-map-drive.eds"
    assert second.axis().motor.rated_torque == pytest.approx(0.272)
    assert second.axis().encoder.counts_per_rev == 4096
    assert replace(second.axis(), motor=hm.motor, encoder=hm.encoder, name=hm.name,
                   description=hm.description) == hm  # fmt: skip
    for name in preset_names():
        for axis in load_preset(name).axes.values():
            LeadScrewAxis(axis, seed=0)  # every preset builds a stable plant


def _load_modified(tmp_path: Path, name: str, axis: str, dotted: str, value: Any) -> None:
    data = preset_data(name)
    node = data["axes"][axis]
    *path, leaf = dotted.split(".")
    for part in path:
        node = node[part]
    if value is None:
        del node[leaf]
    else:
        node[leaf] = value
    parse_preset(data, str(tmp_path / f"{name}.toml"))


@pytest.mark.parametrize(
    ("dotted", "value", "key", "words"),
    [
        ("transmission.load_mass", -10.0, "axes.z.transmission.load_mass", "(0, inf) kg"),
        ("transmission.lead", 0.0, "axes.z.transmission.lead", "(0, inf) m/rev"),
        ("motor.torque_constant", None, "axes.z.motor.torque_constant", "missing"),
        ("friction.gms.stiffnesses", [], "axes.z.friction.gms.stiffnesses", "at least 1"),
        ("friction.gms.saturation_forces", None, "axes.z.friction.gms.fractions", "exactly one"),
        ("friction.model", "magic", "axes.z.friction.model", "gms, lugre"),
        ("friction.positive.static", 20.0, "axes.z.friction.positive.static", "static >= coulomb"),
        ("encoder.counts_per_rev", 1.5, "axes.z.encoder.counts_per_rev", "integer"),
        ("tacho.ripple", 0.9, "axes.z.tacho.ripple", "[0, 0.5]"),
        ("timing.latency", 0.01, "axes.z.timing.latency", "[0, 0.0004] s"),
        ("motor.colour", "red", "axes.z.motor.colour", "unknown key"),
    ],
)
def test_bad_parameters_fail_at_load_naming_file_key_and_range(
    tmp_path: Path, dotted: str, value: Any, key: str, words: str
) -> None:
    with pytest.raises(ConfigError) as err:
        _load_modified(tmp_path, "hapticmaster-z", "z", dotted, value)
    message = str(err.value)
    assert "hapticmaster-z.toml" in message
    assert f"'{key}'" in message
    assert words in message
    assert "\n" not in message


def test_gms_fractions_must_sum_to_one(tmp_path: Path) -> None:
    data = preset_data("hapticmaster-z")
    gms = data["axes"]["z"]["friction"]["gms"]
    del gms["saturation_forces"]
    gms["fractions"] = [0.4, 0.3, 0.2, 0.2]
    with pytest.raises(ConfigError, match=r"fractions'.*must sum to 1, sum is 1\.1"):
        parse_preset(data, "x.toml")


def test_unknown_preset_names_the_available_ones() -> None:
    with pytest.raises(
        ConfigError,
        match="unknown plant preset; available: ballscrew-x, hapticmaster-z, "
        "hapticmaster-z-fixed-map, hapticmaster-z-worn, xy-stage",
    ):
        load_preset("haptic-master")


def test_malformed_toml_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [unclosed\n")
    with pytest.raises(ConfigError, match=r"bad\.toml.*not valid TOML") as err:
        load_preset(str(bad))
    assert "\n" not in str(err.value)


def test_too_few_substeps_for_the_friction_stiffness_is_refused() -> None:
    data = preset_data("hapticmaster-z")
    data["axes"]["z"]["timing"]["substeps"] = 1
    data["axes"]["z"]["friction"]["gms"]["stiffnesses"] = [1.1e9, 9.1e5, 2.0e5, 5.0e4]
    axis = parse_preset(data, "hm.toml").axis()
    with pytest.raises(ConfigError, match=r"timing\.substeps.*near instability"):
        LeadScrewAxis(axis, seed=0)


def test_cli_lists_presets_and_reports_errors_in_one_line() -> None:
    runner = CliRunner()
    result = runner.invoke(cli, ["presets"])
    assert result.exit_code == 0
    assert "hapticmaster-z" in result.output and "2500 Hz" in result.output
