"""Sweep files: points and their order, the values in each point's trial, the random draws,
and errors in one line naming the sweep file and the key."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import pytest

from hil.sweep.points import draw, point_key, sweep_points
from hil.sweep.spec import Draw, load_sweep, sweep_names, sweep_path
from hil.sweep.trials import check_sweep, point_data, point_trial
from hil.trial.spec import TrialSpec, load_trial, trial_path
from kernel.errors import ConfigError

IDENTIFIED_STIFFNESSES = [1.1e7, 9.1e5, 2.0e5, 5.0e4]  # hapticmaster-z.toml, kinds.gms.gms


def _sweep_file(tmp_path: Path, body: str, base: str = "hapticmaster-pd-gms") -> Path:
    path = tmp_path / "my-sweep.toml"
    path.write_text(f'base = "{base}"\n{body}', encoding="utf-8")
    return path


GRID_2X3 = """
seed = [3, 7]
[grid]
"reference.peak_velocity" = [0.05, 0.1]
"compensator.gms.attraction" = [5e3, 1e4, 2e4]
"""


def test_points_are_the_grid_product_in_file_order_with_seeds_innermost(tmp_path: Path) -> None:
    sweep = load_sweep(str(_sweep_file(tmp_path, GRID_2X3)))
    points = sweep_points(sweep)
    assert sweep.name == "my-sweep"  # the file's stem
    assert sweep.size() == len(points) == 12
    assert sweep.swept_keys() == ["reference.peak_velocity", "compensator.gms.attraction", "seed"]
    expected = [(v, c, s) for v in (0.05, 0.1) for c in (5e3, 1e4, 2e4) for s in (3, 7)]
    assert [tuple(p.values.values()) for p in points] == expected
    assert [p.index for p in points] == list(range(12))
    assert points[5].key == (
        '{"compensator.gms.attraction":20000.0,"reference.peak_velocity":0.05,"seed":7}'
    )
    assert len({p.key for p in points}) == 12
    assert point_key({"b": 1, "a": 2.0}, 4) == point_key({"a": 2.0, "b": 1}, 4)  # order-free


def test_the_values_land_in_the_trial_with_the_identified_parameters_kept(tmp_path: Path) -> None:
    sweep = load_sweep(str(_sweep_file(tmp_path, GRID_2X3 + "duration = [2.5]\n")))
    point = sweep_points(sweep)[9]  # peak velocity 0.1, attraction 1e4, seed 7
    spec = point_trial(sweep, point)
    assert spec.name == "my-sweep@9"
    assert spec.seed == 7
    assert spec.duration == 2.5
    assert spec.reference == {"peak_velocity": 0.1}
    assert spec.compensator_kind == "gms"
    gms = spec.compensator["gms"]
    assert gms["attraction"] == 1e4
    assert gms["stiffnesses"] == IDENTIFIED_STIFFNESSES  # filled from the plant's parameters
    assert gms["saturation_forces"] == [14.65, 9.28, 11.03, 4.19]
    assert spec.compensator["positive"]["coulomb"] == 33.0  # the Stribeck curve too
    assert spec.compensator["negative"]["coulomb"] == 32.3
    assert spec.controller["k"] == 3.16e5  # untouched keys of the base
    assert spec.source == str(trial_path("hapticmaster-pd-gms"))
    assert spec.text.startswith(trial_path("hapticmaster-pd-gms").read_text(encoding="utf-8"))
    assert spec.text.endswith(
        "# reference.peak_velocity = 0.1\n# compensator.gms.attraction = 10000.0\n"
        "# duration = 2.5\n# seed = 7\n"
    )
    assert sweep.base_data["compensator"] == {"kind": "gms"}  # the base is not modified
    checked = check_sweep(sweep)
    assert [c.error for c in checked] == [""] * 12
    assert all(isinstance(c.spec, TrialSpec) for c in checked)
    assert checked[9].spec == spec


def test_a_base_file_beside_the_sweep_and_its_output_dropped(tmp_path: Path) -> None:
    text = trial_path("hapticmaster-pd-none").read_text(encoding="utf-8")
    (tmp_path / "trials").mkdir()
    (tmp_path / "trials" / "pd.toml").write_text('output = "x.mcap"\n' + text, encoding="utf-8")
    body = 'name = "k"\n[grid]\n"controller.k" = [2e5, 4e5]\n'
    sweep = load_sweep(str(_sweep_file(tmp_path, body, base="trials/pd.toml")))
    specs = [c.spec for c in check_sweep(sweep)]
    assert [s.controller["k"] if s else None for s in specs] == [2e5, 4e5]
    assert [s.output if s else "-" for s in specs] == [None, None]  # the runner names them
    assert [s.seed if s else None for s in specs] == [1, 1]  # default: the base trial's seed
    assert [s.name if s else None for s in specs] == ["k@0", "k@1"]


@pytest.mark.parametrize(
    ("line", "seeds"),
    [
        ("seed = {range = [4, 8]}", (4, 5, 6, 7, 8)),
        ("seed = [9, 2, 5]", (9, 2, 5)),
        ("seed = 11", (11,)),
        ("", (1,)),
    ],
)
def test_seed_forms(tmp_path: Path, line: str, seeds: tuple[int, ...]) -> None:
    assert load_sweep(str(_sweep_file(tmp_path, line + "\n"))).seeds == seeds


def test_ranges_and_unquoted_dotted_keys(tmp_path: Path) -> None:
    body = (
        "[grid]\nreference.peak_velocity = {linspace = [0.05, 0.15, 3]}\n"
        "controller.k = {geomspace = [1e5, 1e7, 3]}\n"
    )
    sweep = load_sweep(str(_sweep_file(tmp_path, body)))
    assert [a.key for a in sweep.grid] == ["reference.peak_velocity", "controller.k"]
    assert sweep.grid[0].values == pytest.approx((0.05, 0.1, 0.15))
    assert sweep.grid[1].values == pytest.approx((1e5, 1e6, 1e7))


MC = """
seed = {{range = [1, {n}]}}
draw_seed = {draw_seed}
[grid]
"compensator.gms.attraction" = [5e3, 1e4]
[random]
"reference.acceleration" = {{normal = [0.1, 0.01]}}
"reference.peak_velocity" = {{uniform = [0.05, 0.1]}}
"""


def test_random_draws_repeat_and_do_not_depend_on_order_or_grid(tmp_path: Path) -> None:
    sweep = load_sweep(str(_sweep_file(tmp_path, MC.format(n=20, draw_seed=3))))
    points = sweep_points(sweep)
    again = sweep_points(load_sweep(sweep.source))
    assert [p.values for p in points] == [p.values for p in again]
    by_seed = {}
    for p in points:  # both attraction values see the same draws at one seed
        drawn = (p.values["reference.acceleration"], p.values["reference.peak_velocity"])
        assert by_seed.setdefault(p.seed, drawn) == drawn
    assert len({d[0] for d in by_seed.values()}) == 20  # differ from seed to seed
    assert all(0.05 <= d[1] <= 0.1 for d in by_seed.values())
    # a point's draw is a function of (draw_seed, seed, key) only: any order, any subset
    d = sweep.random[0]
    assert draw(d, 3, 17) == by_seed[17][0]
    assert [draw(d, 3, s) for s in (20, 1, 5)] == [by_seed[s][0] for s in (20, 1, 5)]
    other = load_sweep(str(_sweep_file(tmp_path, MC.format(n=20, draw_seed=4))))
    assert sweep_points(other)[0].values["reference.acceleration"] != by_seed[1][0]
    assert draw(Draw("other.key", "normal", (0.1, 0.01)), 3, 17) != by_seed[17][0]


def test_random_draws_follow_their_distribution() -> None:
    d = Draw("plant.friction.coulomb_scale", "normal", (1.0, 0.1))
    normal = [draw(d, 0, s) for s in range(1, 2001)]
    assert statistics.fmean(normal) == pytest.approx(1.0, abs=4 * 0.1 / 2000**0.5)
    assert statistics.stdev(normal) == pytest.approx(0.1, rel=0.06)
    uniform = [draw(Draw("k", "uniform", (2.0, 3.0)), 0, s) for s in range(2000)]
    assert min(uniform) >= 2.0 and max(uniform) < 3.0
    assert statistics.fmean(uniform) == pytest.approx(2.5, abs=0.03)
    lognormal = [draw(Draw("k", "lognormal", (0.0, 0.2)), 0, s) for s in range(2000)]
    assert min(lognormal) > 0.0
    assert statistics.median(lognormal) == pytest.approx(1.0, abs=0.03)


def _error(tmp_path: Path, body: str) -> ConfigError:
    path = _sweep_file(tmp_path, body)
    with pytest.raises(ConfigError) as caught:
        check_sweep(load_sweep(str(path)))
    err = caught.value
    assert "\n" not in str(err)
    assert err.source == str(path), str(err)
    return err


@pytest.mark.parametrize(
    ("body", "key", "expected"),
    [
        ('[grid]\n"reference.peak_velocty" = [0.1]\n', 'grid."reference.peak_velocty"',
         "not a parameter of 'reversal'"),
        ('[grid]\n"compensator.gms.atraction" = [1e4]\n', 'grid."compensator.gms.atraction"',
         "unknown key"),
        ('[grid]\n"compensator.gms.attraction" = [1e4, -1.0]\n',
         'grid."compensator.gms.attraction"', "got -1.0 (point 1)"),
        ('[grid]\n"reference.peak_velocity" = [0.1, -0.1]\n', 'grid."reference.peak_velocity"',
         "a number in (0, inf) m/s, got -0.1 (point 1)"),
        ("[grid]\ndurtion = [2.0]\n", "grid.durtion", "unknown key"),
        ("[grid]\nplant = ['no-such-plant']\n", "grid.plant", "unknown plant preset"),
        ("[grid]\nduration = 2.0\n", "grid.duration", "a list of values"),
        ("[grid]\nseed = [1, 2]\n", "grid.seed", "cannot be swept"),
        ('[grid]\n"reference.peak_velocity" = [0.1, 0.1]\n', 'grid."reference.peak_velocity"',
         "distinct values"),
        ('[grid]\ncompensator = [{kind = "none"}]\n"compensator.kind" = ["gms"]\n',
         'grid."compensator.kind"', "overlaps grid.compensator"),
        ('[random]\n"reference.peak_velocty" = {normal = [0.1, 0.01]}\n',
         'random."reference.peak_velocty"', "not a parameter"),
        ('[random]\n"reference.stroke" = {gauss = [0.2, 0.01]}\n', 'random."reference.stroke"',
         "one of {normal = [mean, sigma]}"),
        ('[random]\n"reference.stroke" = {uniform = [0.3, 0.2]}\n',
         'random."reference.stroke".uniform', "low < high"),
        ("sed = 3\n", "sed", "unknown key"),
        ("seed = {range = [5, 2]}\n", "seed.range", "first <= last"),
        ("seed = {range = [0, 4000000]}\n", "seed.range", "at most 1000000"),
        ('seed = {range = [1, 1000]}\n[grid]\n"controller.k" = {linspace = [1e5, 2e5, 1001]}\n',
         "grid", "at most 1000000 points, got 1001000"),
        ("seed = -1\n", "seed", "an integer in [0,"),
    ],
)  # fmt: skip
def test_errors_name_the_sweep_file_and_key(
    tmp_path: Path, body: str, key: str, expected: str
) -> None:
    err = _error(tmp_path, body)
    assert err.key == key, str(err)
    assert expected in err.expected, str(err)


def test_an_unknown_base_is_named_by_the_base_key(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('base = "no-such-trial"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"s\.toml: 'base': unknown trial"):
        load_sweep(str(path))
    path.write_text('base = "nowhere/t.toml"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"s\.toml: 'base': a trial file: .*nowhere/t\.toml"):
        load_sweep(str(path))


def test_a_draw_some_points_refuse_is_their_error_not_the_sweeps(tmp_path: Path) -> None:
    # peak velocity ~ N(0.02, 0.02): about one point in six draws a velocity <= 0
    body = (
        'seed = {range = [1, 30]}\n[random]\n"reference.peak_velocity" = {normal = [0.02, 0.02]}\n'
    )
    checked = check_sweep(load_sweep(str(_sweep_file(tmp_path, body))))
    refused = [c for c in checked if c.spec is None]
    draws = [c.point.values["reference.peak_velocity"] for c in checked]
    assert len(refused) == sum(v <= 0.0 for v in draws) > 0
    assert all(c.spec is not None for c in checked if c.point.values["reference.peak_velocity"] > 0)
    first = refused[0]
    assert first.error.startswith(
        f"{tmp_path / 'my-sweep.toml'}: 'random.\"reference.peak_velocity\"'"
    )
    assert f"(point {first.point.index})" in first.error
    # a draw every point refuses is the file's error
    body = '[random]\n"reference.peak_velocity" = {normal = [-1.0, 0.01]}\n'
    assert _error(tmp_path, body).key == 'random."reference.peak_velocity"'


def test_plant_keys_set_the_preset_and_the_plant_overrides(tmp_path: Path) -> None:
    body = (
        '[grid]\nplant = ["hapticmaster-z"]\n"plant.friction.positive.coulomb" = [30.0]\n'
        '[random]\n"plant.friction.coulomb_scale" = {normal = [1.0, 0.05]}\n'
    )
    sweep = load_sweep(str(_sweep_file(tmp_path, body)))
    (point,) = sweep_points(sweep)
    data = point_data(sweep, point)
    assert data["plant"] == "hapticmaster-z"
    scale = point.values["plant.friction.coulomb_scale"]
    overrides = {"friction.positive.coulomb": 30.0, "friction.coulomb_scale": scale}
    assert data["plant_overrides"] == overrides
    spec = point_trial(sweep, point)
    assert spec.plant_overrides is not None and dict(spec.plant_overrides) == overrides


def test_the_shipped_examples() -> None:
    assert {"gms-attraction", "hapticmaster-coulomb-mc"} <= set(sweep_names())
    assert sweep_path("gms-attraction").is_file()
    sweep = load_sweep("gms-attraction")
    checked = check_sweep(sweep)
    assert len(checked) == 25 and all(c.spec is not None for c in checked)
    attraction = [c.spec.compensator["gms"]["attraction"] for c in checked if c.spec]
    assert sorted(set(attraction)) == [1e3, 3e3, 1e4, 3e4, 1e5]
    mc = load_sweep("hapticmaster-coulomb-mc")
    scales = [p.values["plant.friction.coulomb_scale"] for p in sweep_points(mc)]
    assert len(scales) == 50 and mc.swept_keys() == ["seed", "plant.friction.coulomb_scale"]
    assert all(0.9 <= x <= 1.1 for x in scales)  # uniform within +-10 %
    assert statistics.fmean(scales) == pytest.approx(1.0, abs=4 * 0.2 / 12**0.5 / 50**0.5)
    mc_checked = check_sweep(mc)
    assert all(c.spec is not None and c.spec.plant_overrides for c in mc_checked)
    assert json.loads(sweep_points(mc)[0].key) == {"seed": 1}


def test_a_plant_key_the_preset_lacks_fails_before_anything_runs_its_value_in_the_row(
    tmp_path: Path,
) -> None:
    """A misspelt override (a key the plant has no value for) is the sweep's error; a value
    the plant refuses (a Coulomb level above the static one) is left to the point's row."""
    for key, has in (
        ("friction.coulomb_scal", "friction has: model"),
        ("friction.positive.colomb", "friction.positive has: coulomb"),
    ):
        err = _error(tmp_path, f'[grid]\n"plant.{key}" = [1.0, 1.1]\n')
        assert err.key == f'grid."plant.{key}"' and has in err.expected, str(err)
    path = _sweep_file(tmp_path, '[grid]\n"plant.friction.coulomb_scale" = [1.0, 1.5]\n')
    checked = check_sweep(load_sweep(str(path)))
    assert all(c.spec is not None for c in checked)


def test_a_swept_plant_key_replaces_the_base_trials_nested_override(tmp_path: Path) -> None:
    """TOML nests ``friction.coulomb_scale = 1.05`` in the base's [plant_overrides]; the
    sweep's ``plant.friction.coulomb_scale`` replaces it, the base's other overrides stay."""
    base = load_trial("hapticmaster-pd-gms")
    text = base.text + "\n[plant_overrides]\nfriction.coulomb_scale = 1.05\nmass_scale = 0.9\n"
    (tmp_path / "base.toml").write_text(text, encoding="utf-8")
    body = '[grid]\n"plant.friction.coulomb_scale" = [0.95, 1.1]\n'
    sweep = load_sweep(str(_sweep_file(tmp_path, body, base="base.toml")))
    specs = [c.spec for c in check_sweep(sweep)]
    assert [dict(s.plant_overrides or {}) for s in specs if s] == [
        {"friction.coulomb_scale": 0.95, "mass_scale": 0.9},
        {"friction.coulomb_scale": 1.1, "mass_scale": 0.9},
    ]
