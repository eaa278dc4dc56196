"""Plant overrides: each changes exactly the parameters it names, bad ones fail before anything
starts naming the trial file and ``plant_overrides.KEY``, they cross to the drive process as
JSON, change the truth of a run and are recorded; the compensator does not see them."""

from __future__ import annotations

import copy
import pickle
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from drive_emulator.overrides import PlantOverrides, parse_overrides
from drive_emulator.params import AxisParams
from drive_emulator.presets import load_preset, parse_preset, preset_path
from hil.cli.main import cli
from hil.recording import read_recording
from hil.trial.prepare import check_plant_overrides, prepare_trial, recording_metadata
from hil.trial.runner import run_trial
from hil.trial.spec import BusSpec, load_trial, parse_trial, trial_path
from kernel.errors import ConfigError
from tests.conftest import preset_data


def _axes(preset: str, raw: dict[str, Any], axis: str | None = None) -> tuple[AxisParams, ...]:
    """The preset's axis as shipped and with the overrides ``raw``."""
    overrides = parse_overrides(raw, "trial.toml")
    return load_preset(preset).axis(axis), load_preset(preset, overrides).axis(axis)


def test_coulomb_scale_scales_both_sides_and_nothing_else() -> None:
    base, over = _axes("hapticmaster-z", {"friction": {"coulomb_scale": 1.1}})
    assert base.friction.curve is not None and over.friction.curve is not None
    assert over.friction.curve.positive.coulomb == pytest.approx(36.3)
    assert over.friction.curve.negative.coulomb == pytest.approx(35.53)
    positive = replace(over.friction.curve.positive, coulomb=33.0)
    negative = replace(over.friction.curve.negative, coulomb=32.3)
    curve = replace(over.friction.curve, positive=positive, negative=negative)
    assert curve == base.friction.curve
    assert replace(over, friction=replace(over.friction, curve=curve)) == base


@pytest.mark.parametrize(
    ("key", "factor", "field", "values"),
    [
        ("friction.static_scale", 1.1, "static", (47.3, 46.2)),
        ("friction.viscous_scale", 2.0, "viscous", (300.0, 280.0)),
    ],
)
def test_static_and_viscous_scales_change_their_level_of_both_sides_only(
    key: str, factor: float, field: str, values: tuple[float, float]
) -> None:
    base, over = _axes("hapticmaster-z", {key: factor})
    assert base.friction.curve is not None and over.friction.curve is not None
    sides = (over.friction.curve.positive, over.friction.curve.negative)
    assert [getattr(s, field) for s in sides] == pytest.approx(values)
    base_sides = (base.friction.curve.positive, base.friction.curve.negative)
    restored = [
        replace(s, **{field: getattr(b, field)}) for s, b in zip(sides, base_sides, strict=True)
    ]
    curve = replace(over.friction.curve, positive=restored[0], negative=restored[1])
    assert replace(over, friction=replace(over.friction, curve=curve)) == base


def test_stiffness_scale_scales_every_gms_stiffness_only() -> None:
    base, over = _axes("hapticmaster-z", {"friction.stiffness_scale": 2.0})
    assert base.friction.gms is not None and over.friction.gms is not None
    assert over.friction.gms.stiffnesses == pytest.approx((2.2e7, 1.82e6, 4.0e5, 1.0e5))
    gms = replace(over.friction.gms, stiffnesses=base.friction.gms.stiffnesses)
    assert replace(over, friction=replace(over.friction, gms=gms)) == base


def test_stiffness_scale_scales_lugre_sigma0() -> None:
    data = preset_data("hapticmaster-z")
    friction = data["axes"]["z"]["friction"]
    friction["model"] = "lugre"
    del friction["gms"]
    friction["lugre"] = {"sigma0": 1.0e6, "sigma1": 4000.0}
    base = parse_preset(data, "lugre.toml").axis()
    overrides = parse_overrides({"friction.stiffness_scale": 0.5}, "trial.toml")
    over = parse_preset(data, "lugre.toml", overrides).axis()
    assert over.friction.lugre is not None
    assert (over.friction.lugre.sigma0, over.friction.lugre.sigma1) == (5.0e5, 4000.0)
    assert replace(over, friction=replace(over.friction, lugre=base.friction.lugre)) == base


@pytest.mark.parametrize(
    ("key", "factor", "amplitude", "displacement"),
    [("friction.coulomb_scale", 1.5, 1.5, 1.0), ("friction.stiffness_scale", 2.0, 1.0, 0.5)],
)
def test_rolling_scales_change_the_amplitude_or_the_presliding_displacement(
    key: str, factor: float, amplitude: float, displacement: float
) -> None:
    base, over = _axes("ballscrew-x", {key: factor})
    assert base.friction.rolling is not None and over.friction.rolling is not None
    a0 = 2.431 / (0.012 / (2 * np.pi))  # N at the nut: A0 [N m] / R
    assert over.friction.rolling.amplitude == pytest.approx(a0 * amplitude, rel=1e-12)
    assert over.friction.rolling.presliding_displacement == pytest.approx(10e-6 * displacement)
    assert over.friction.rolling.viscous == base.friction.rolling.viscous
    friction = replace(over.friction, rolling=base.friction.rolling)
    assert replace(over, friction=friction) == base


def test_mass_scale_scales_the_load_mass_only() -> None:
    base, over = _axes("ballscrew-x", {"mass_scale": 2.0})
    assert over.transmission.load_mass == pytest.approx(5.46)
    transmission = replace(over.transmission, load_mass=2.73)
    assert replace(over, transmission=transmission) == base


def test_mass_scale_keeps_a_coupling_resonance_the_preset_gives() -> None:
    """The HapticMaster preset gives its structural mode as 50 Hz: with more mass the
    stiffness follows so that the mode stays (documented)."""
    base, over = _axes("hapticmaster-z", {"mass_scale": 2.0})
    assert over.transmission.load_mass == 18.0
    assert over.transmission.coupling_stiffness > base.transmission.coupling_stiffness
    assert replace(over.transmission, load_mass=9.0) != base.transmission
    assert over.friction == base.friction and over.motor == base.motor


def test_overrides_apply_to_every_axis_after_inherit() -> None:
    overrides = parse_overrides({"mass_scale": 1.1}, "trial.toml")
    xy = load_preset("xy-stage", overrides)
    assert xy.axes["x"].transmission.load_mass == pytest.approx(2.73 * 1.1)
    assert xy.axes["y"].transmission.load_mass == pytest.approx(8.73 * 1.1)


def test_a_replacement_then_its_scale() -> None:
    base, over = _axes("hapticmaster-z", {"friction.positive.coulomb": 30.0})
    assert over.friction.curve is not None and base.friction.curve is not None
    assert over.friction.curve.positive.coulomb == 30.0
    assert over.friction.curve.negative == base.friction.curve.negative
    _, both = _axes(
        "hapticmaster-z", {"friction.positive.coulomb": 30.0, "friction.coulomb_scale": 1.1}
    )
    assert both.friction.curve is not None
    assert both.friction.curve.positive.coulomb == pytest.approx(33.0)
    assert both.friction.curve.negative.coulomb == pytest.approx(35.53)


def test_a_list_replacement() -> None:
    raw = {
        "friction.gms.stiffnesses": [1.0e7, 1.0e6],
        "friction.gms.saturation_forces": [30.0, 10.0],
    }
    _, over = _axes("hapticmaster-z", raw)
    assert over.friction.gms is not None
    assert over.friction.gms.stiffnesses == (1.0e7, 1.0e6)
    assert over.friction.gms.fractions == pytest.approx((0.75, 0.25))


def test_nested_tables_and_quoted_dotted_keys_are_the_same() -> None:
    nested = tomllib.loads(
        "[plant_overrides]\nfriction.coulomb_scale = 1.1\n"
        "[plant_overrides.transmission]\nload_mass = 10.0\n"
    )["plant_overrides"]
    quoted = tomllib.loads(
        '[plant_overrides]\n"friction.coulomb_scale" = 1.1\n"transmission.load_mass" = 10.0\n'
    )["plant_overrides"]
    assert nested != quoted  # TOML nests the one, not the other
    a, b = parse_overrides(nested, "a.toml"), parse_overrides(quoted, "b.toml")
    assert a == b == {"friction.coulomb_scale": 1.1, "transmission.load_mass": 10.0}
    assert hash(a) == hash(b)
    assert load_preset("hapticmaster-z", a) == load_preset("hapticmaster-z", b)


def test_overrides_are_frozen_copy_and_pickle() -> None:
    o = parse_overrides({"friction.gms.stiffnesses": [1.0, 2.0]}, "t.toml")
    assert o["friction.gms.stiffnesses"] == (1.0, 2.0)
    with pytest.raises(AttributeError):
        o.source = "x"
    assert copy.deepcopy(o) == o and pickle.loads(pickle.dumps(o)) == o


def test_json_round_trip_and_strict_reading() -> None:
    o = parse_overrides(
        {
            "friction": {"coulomb_scale": 1.5, "positive": {"coulomb": 30}},
            "friction.gms.stiffnesses": [1.0e7, 2.0e6],
            "velocity_source": "encoder",
            "transmission.torsion": True,
        },
        "t.toml",
    )
    text = o.to_json()
    assert "\n" not in text
    back = PlantOverrides.from_json(text)
    assert back == o and back.to_json() == text
    assert isinstance(back["friction.positive.coulomb"], int)
    assert PlantOverrides.from_json("{}") == PlantOverrides() == {}
    for bad, words in [
        ("[1]", "a JSON object"),
        ("{", "a JSON object"),
        ('{"mass_scale": NaN}', "NaN"),
        ('{"mass_scale": 1.0, "mass_scale": 2.0}', "given twice"),
        ('{"friction.gms.stiffnesses": [[1.0]]}', "a number, string, boolean or list"),
        ('{"mass_scale": "2"}', "'mass_scale': a number in (0, inf)"),
        ('{"bad key": 1}', "a dotted key"),
    ]:
        with pytest.raises(ConfigError, match="--plant-overrides") as err:
            PlantOverrides.from_json(bad)
        assert words in str(err.value), bad


GOOD_TRIAL = trial_path("hapticmaster-pd-gms").read_text(encoding="utf-8")


def _trial(tmp_path: Path, overrides: str, extra: str = "") -> Path:
    path = tmp_path / "over.toml"
    path.write_text(f"{GOOD_TRIAL}\n{extra}\n[plant_overrides]\n{overrides}\n", encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("line", "key", "words"),
    [
        ("friction.positive.colomb = 30.0", "friction.positive.colomb", "friction.positive has:"),
        ("frictoin.coulomb = 30.0", "frictoin.coulomb", "the axis table has: velocity_source"),
        ("friction.positive = 30.0", "friction.positive", "is a table"),
        ('friction.positive.coulomb = "high"', "friction.positive.coulomb", "got 'high'"),
        ("friction.positive.coulomb = -1", "friction.positive.coulomb", "[0, inf) N, got -1"),
        ("encoder.counts_per_rev = 1.5", "encoder.counts_per_rev", "an integer"),
        ("friction.coulomb_scale = 0", "friction.coulomb_scale", "(0, inf), got 0"),
        ("friction.static_scale = -2.0", "friction.static_scale", "(0, inf), got -2.0"),
        ("mass_scale = true", "mass_scale", "a number in (0, inf), got True"),
        ("friction.coulomb_scale = 1.5", "friction.coulomb_scale", "static >= coulomb"),
        ("friction.stiffness_scale = 1e3", "friction.stiffness_scale", "near instability"),
        ("friction.grip_scale = 2.0", "friction.grip_scale", "the scale keys are"),
        ("friction.gms.stiffnesses = [1e7]", "friction.gms.stiffnesses", "1 numbers, got 4"),
    ],
)
def test_a_bad_override_fails_before_anything_starts_naming_the_trial_and_key(
    tmp_path: Path, line: str, key: str, words: str
) -> None:
    path = _trial(tmp_path, line)
    with pytest.raises(ConfigError) as err:
        prepare_trial(load_trial(str(path)), output=tmp_path / "never.mcap")
    message = str(err.value)
    assert message.startswith(f"{path}: 'plant_overrides.{key}': "), message
    assert words in message
    assert "hapticmaster-z.toml" not in message and "\n" not in message
    assert not (tmp_path / "never.mcap").exists()


def test_hil_run_reports_a_bad_override_in_one_line(tmp_path: Path) -> None:
    path = _trial(tmp_path, "friction.positive.coulomb = -1")
    result = CliRunner().invoke(cli, ["run", str(path), "--out", str(tmp_path / "x.mcap")])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert lines[-1].startswith(f"Error: {path}: 'plant_overrides.friction.positive.coulomb': ")


def test_an_empty_subtable_and_a_key_given_twice_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"'plant_overrides\.friction': an empty table"):
        load_trial(str(_trial(tmp_path, "friction = {}")))
    twice = '"friction.coulomb_scale" = 1.1\nfriction.coulomb_scale = 1.2'
    with pytest.raises(ConfigError, match=r"'plant_overrides\.friction\.coulomb_scale': given"):
        load_trial(str(_trial(tmp_path, twice)))


def test_overrides_on_a_real_drive_are_refused(tmp_path: Path) -> None:
    text = GOOD_TRIAL + '\n[bus]\ninterface = "virtual"\n[plant_overrides]\nmass_scale = 1.1\n'
    with pytest.raises(ConfigError, match=r"'plant_overrides': a drive on a \[bus\]"):
        parse_trial(tomllib.loads(text), "real.toml", text)
    spec = load_trial(str(_trial(tmp_path, "mass_scale = 1.1")))
    with pytest.raises(ConfigError, match=r"over\.toml: 'plant_overrides': a real drive"):
        check_plant_overrides(replace(spec, bus=BusSpec(interface="virtual")))  # --real-drive


def test_the_compensator_and_the_controller_side_do_not_see_the_overrides(
    tmp_path: Path,
) -> None:
    plain = load_trial("hapticmaster-pd-gms")
    over = load_trial(str(_trial(tmp_path, "friction.coulomb_scale = 1.2\nmass_scale = 1.5")))
    a = prepare_trial(plain, output=tmp_path / "a.mcap")
    b = prepare_trial(over, output=tmp_path / "b.mcap")
    assert a.spec.compensator == b.spec.compensator  # the identified parameters
    assert a.plan.rate == b.plan.rate and a.law.mass == b.law.mass == 22.1


def test_recording_metadata_holds_the_overrides_beside_the_untouched_preset(
    tmp_path: Path,
) -> None:
    over = load_trial(str(_trial(tmp_path, "friction.coulomb_scale = 1.2")))
    plan = prepare_trial(over, output=tmp_path / "x.mcap").plan
    plant = recording_metadata(over, plan)["plant"]
    assert plant["overrides"] == '{"friction.coulomb_scale": 1.2}'
    assert plant["preset_toml"] == preset_path("hapticmaster-z").read_text(encoding="utf-8")
    assert (
        '"plant_overrides": {"friction.coulomb_scale": 1.2}'
        in (recording_metadata(over, plan)["trial"]["resolved"])
    )
    none = load_trial("hapticmaster-pd-gms")
    assert recording_metadata(none, plan)["plant"]["overrides"] == "{}"


def test_a_run_with_overrides_has_other_truth_and_records_them(tmp_path: Path) -> None:
    """The ball screw's rolling friction saturates at its amplitude: 1.5 times it."""
    base = load_trial("ballscrew-x-pid-none").with_overrides(duration=0.2)
    overrides = parse_overrides({"friction": {"coulomb_scale": 1.5}}, base.source)
    peaks, recordings = [], []
    for name, spec in (("plain", base), ("over", replace(base, plant_overrides=overrides))):
        out = tmp_path / f"{name}.mcap"
        result = run_trial(spec, output=out)
        assert result.cycles == result.planned_cycles == 400 and result.aborted == ""
        rec = read_recording(out)
        assert len(rec.truth) == 400
        peaks.append(float(np.max(np.abs(rec.truth["friction_force"]))))
        recordings.append(rec)
    assert peaks[0] == pytest.approx(2.431 / (0.012 / (2 * np.pi)), rel=1e-9)
    assert peaks[1] == pytest.approx(1.5 * peaks[0], rel=1e-9)
    plain, over = (r.metadata["plant"] for r in recordings)
    assert plain["overrides"] == "{}"
    assert PlantOverrides.from_json(over["overrides"]) == {"friction.coulomb_scale": 1.5}
    assert over["preset_toml"] == plain["preset_toml"]
    # the controller side ran the same law: the friction feedforward (none) and the reference
    for column in ("ref_position", "u_friction"):
        np.testing.assert_array_equal(recordings[0].cycles[column], recordings[1].cycles[column])


def test_hil_drive_reports_bad_plant_overrides_in_one_line() -> None:
    args = ["drive", "--plant", "ballscrew-x", "--plant-overrides", '{"friction.static_scale": 2}']
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1
    assert result.output.strip().splitlines()[-1] == (
        "Error: --plant-overrides: 'friction.static_scale': nothing to scale in plant "
        "ballscrew-x axis x (friction model 'rolling'): scales static of both sides "
        "(static, lugre, gms)"
    )
