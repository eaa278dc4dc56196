"""hil identify: the excitations, the friction-map and break-away fits, the parameter files,
the compensator's parameter file in a trial, and the command (one break-away run on the bus
engine, read back from its MCAP; the fits on recordings and a CSV)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib import image

from drive_emulator.overrides import PlantOverrides
from drive_emulator.presets import load_preset
from drive_emulator.truth import build_friction_truth
from hil.cli.main import cli
from hil.compensation.presets import COMPENSATOR_PRESETS
from hil.control.excitation import ForceRamps, PreslidingLoop
from hil.control.open_loop import GatedController
from hil.control.pid import PD
from hil.identify.errors import IdentificationError
from hil.identify.experiments import (
    RAMP_STOP_DISTANCE,
    Identified,
    Setup,
    _cap_saturation,
    _presliding_regime,
    encoder_resolution,
    experiment_trial,
    fit_record,
    identify,
    read_record,
    record_of,
    resolution_from_frames,
)
from hil.identify.friction_map_fit import fit_friction_map, fit_stribeck, stribeck_force
from hil.identify.params_file import write_parameters
from hil.recording import Recording, read_recording
from hil.reference.constant_velocity import RunsReference, velocity_sweep
from hil.reference.factory import build_reference
from hil.trial.prepare import prepare_trial
from hil.trial.spec import parse_trial
from kernel.errors import ConfigError
from kernel.tables import read_toml

H = 1.0 / 2500.0
# 002 Table 5.1, + direction (the shipped compensator preset)
TABLE_5_1 = {"coulomb": 33.0, "static": 43.0, "viscous": 150.0, "stribeck_velocity": 0.0025,
             "shape": 0.7}  # fmt: skip


def test_velocity_sweep_stays_in_the_stroke_with_bounded_acceleration_and_settled_parts() -> None:
    velocities = list(np.geomspace(1e-3, 0.2, 5))
    stroke = (-0.10, 0.15)
    runs = velocity_sweep(velocities, stroke, acceleration=2.0, map_velocity=0.01)
    ref = RunsReference(runs, 2.0)
    t = np.arange(0.0, ref.duration, H)
    samples = [ref.sample(k) for k in t]
    x = np.array([s.position for s in samples])
    a = np.array([s.acceleration for s in samples])
    assert stroke[0] < x.min() and x.max() < stroke[1]
    assert np.abs(a).max() <= 2.0 + 1e-9
    parts = ref.constant_parts("sweep")
    assert sorted({round(abs(p.velocity), 9) for p in parts}) == [round(v, 9) for v in velocities]
    assert {math.copysign(1, p.velocity) for p in parts} == {1.0, -1.0}
    for p in parts:  # constant velocity over the part, after the settle
        inside = [ref.sample(tt) for tt in np.linspace(p.start, p.end - 1e-9, 7)]
        assert all(s.velocity == p.velocity and s.acceleration == 0.0 for s in inside)
        assert p.end - p.start >= 0.05
    maps = ref.constant_parts("map")
    assert len(maps) == 2 and min(m.distance for m in maps) > 0.2


def test_a_velocity_too_fast_for_the_stroke_is_refused_naming_it() -> None:
    with pytest.raises(ConfigError, match="velocities"):
        build_reference("constant-velocity", {"velocities": [3.0], "stroke": [-0.1, 0.1]}, "t.toml")


def test_gated_controller_is_off_in_its_window_and_fades_the_error_back_in() -> None:
    inner = PD(1e5, 0.0, 100.0, h=H)
    gated = GatedController(PD(1e5, 0.0, 100.0, h=H), [(0.1, 0.2)], return_time=0.1)
    out = [gated.step(1e-3) for _ in range(int(0.4 / H))]
    ref = inner.step(1e-3)
    assert out[0] == pytest.approx(ref)
    assert all(u == 0.0 for u in out[int(0.1 / H) + 1 : int(0.2 / H)])
    assert abs(out[int(0.2 / H) + 1]) < 0.01 * abs(ref)  # bumpless: the error faded in
    assert out[-1] == pytest.approx(ref, rel=1e-6)


def test_force_ramp_rises_at_its_rate_and_stops_once_the_axis_slides() -> None:
    ramps = ForceRamps([1.0], [-1], rate=20.0, level=60.0, stop_distance=1e-3, window=3.5)
    assert ramps.force(0.5, 0.0) == 0.0
    assert ramps.force(1.0, 0.0) == 0.0
    assert ramps.force(2.0, 0.0) == pytest.approx(-20.0)
    assert ramps.force(2.5, -0.5e-3) == pytest.approx(-30.0)
    assert ramps.force(2.6, -1.1e-3) == 0.0
    assert ramps.force(2.7, 0.0) == 0.0  # stays cut for the rest of the window
    assert ramps.open_windows == ((1.0, 4.5),)


# 002 Table 6.1's elements: stiffness [N/m], saturation force [N]
GMS_K = np.array([1.1e7, 9.1e5, 2.0e5, 5.0e4])
GMS_W = np.array([14.65, 9.28, 11.03, 4.19])


def _quasi_static_turn(forces: np.ndarray, target: float) -> np.ndarray:
    """Maxwell-slip elements (002 Table 6.1) driven quasi-statically to the total force
    ``target`` [N] from their forces ``forces`` [N]: the elements' forces there."""
    s = 1.0 if target >= forces.sum() else -1.0
    travel = np.maximum((GMS_W - s * forces) / GMS_K, 0.0)  # [m] to each one's saturation
    knots = np.concatenate([[0.0], np.sort(travel)])
    total = np.minimum(knots[:, None], travel[None, :]) @ GMS_K
    needed = s * (target - forces.sum())
    assert needed <= total[-1] + 1e-9, "the elements slide"
    return forces + s * GMS_K * np.minimum(np.interp(needed, total, knots), travel)


def test_the_wipe_out_leaves_the_elements_of_the_loop_without_memory() -> None:
    """The decaying alternating force before a presliding loop (the axis held by its
    controller does not rest in the virgin state): from either full saturation (after a
    slide) or from rest, every element ends within one decrement (amplitude / wipe cycles) of
    zero force, and the loop starts where its fits expect it: at zero force, feedback off."""
    amplitude, wipe = 34.0, 20
    loop = PreslidingLoop(amplitude, 4.0, 3, start=1.0, wipe_cycles=wipe, wipe_period=0.25)
    assert loop.loop_start == pytest.approx(6.0) and loop.open_windows == ((1.0, 18.0),)
    t = np.arange(1.0, loop.loop_start, 1e-4)
    force = np.array([loop.force(v, 0.0) for v in t])
    assert np.max(np.abs(force)) <= amplitude and abs(force[-1]) < 0.1
    assert loop.force(loop.loop_start + 1.0, 0.0) == pytest.approx(amplitude)  # the loop's top
    step = np.diff(force)
    turns = [i for i in range(1, step.size) if step[i] * step[i - 1] < 0.0] + [force.size - 1]
    assert len(turns) == 2 * wipe + 1  # two turns a cycle, then back to zero
    for start in (GMS_W, -GMS_W, np.zeros(4)):
        forces = start.copy()
        for i in turns:
            forces = _quasi_static_turn(forces, float(force[i]))
        assert np.max(np.abs(forces)) < amplitude / wipe, start
    with pytest.raises(ConfigError, match="wipe_cycles"):
        PreslidingLoop(amplitude, 4.0, 3, wipe_cycles=-1)


RATE_FREE = {
    "friction.positive.stribeck_velocity": 0.25,
    "friction.negative.stribeck_velocity": 0.3,
}
"""The HapticMaster's Stribeck velocities x100: g(v) stays Fs at the creep of a presliding loop
(at 3e-4 m/s 002's curve is 2 N below it), so its GMS is a rate-independent Maxwell-slip."""


def test_a_rate_independent_loop_is_reproduced_and_its_presliding_regime_measured(
    tmp_path: Path,
) -> None:
    """The whole experiment (break-away probe, loop read in counts, drive, noise) on a plant
    whose presliding is rate-independent: the Maxwell-slip least squares reproduce its loop
    within 1 % of the force range (on the HapticMaster itself, seed 2: 13.7 %, its Stribeck
    curve lowering the elements' levels while they slip); the presliding displacement is the
    truth's, 2 alpha_4 g(0) s(0) / k_4 over both directions, within 15 % (below it: the loop
    at 0.9 of break-away sees elements 3 and 4 as one spring)."""
    seed = 2
    result = identify("hysteresis", Setup(seed=seed, overrides=RATE_FREE), engine="direct",
                      output=tmp_path / "loop.mcap")  # fmt: skip
    assert result.residuals["maxwell_slip_least_squares"] < 0.01
    friction = load_preset("hapticmaster-z", PlantOverrides(RATE_FREE)).axes["z"].friction
    assert friction.gms is not None and friction.curve is not None
    reach = max(
        a / k for a, k in zip(friction.gms.fractions, friction.gms.stiffnesses, strict=True)
    )
    levels = friction.curve.positive.static + friction.curve.negative.static
    truth = reach * levels * build_friction_truth(friction, seed).scale_at(0.0)
    measured = result.values["presliding"]["presliding_displacement"]
    assert measured == pytest.approx(truth, rel=0.15), (measured, truth)
    assert result.values["presliding"]["loop_width"] < 0.7 * truth
    # fitted again from the recording, the probe's recording beside it gives the level
    again = fit_record("hysteresis", read_record(tmp_path / "loop.mcap"), "hapticmaster-z")
    assert again.values["presliding"]["presliding_displacement"] == measured
    assert tmp_path / "loop-breakaway.mcap" in again.recordings


def test_the_presliding_regime_is_at_the_break_away_whichever_fit_the_file_gets() -> None:
    """The same loop's two Maxwell-slip fits (seed 2 of the rate-independent plant): the least
    squares leave the last element at 233 N (lowered to the break-away), the construction ends
    it at the loop's top, 37.2 N in all (raised to it); both files' elements slip together at
    the break-away and give one presliding displacement, 2 (level - W1 - W2) / k3."""
    level = 43.176
    fits = {
        "least-squares": ([15.62e6, 805390.0, 207866.0], [16.86, 8.956, 233.2]),
        "construction": ([12.72e6, 818070.0, 210482.0], [16.45, 9.198, 11.52]),
    }
    for name, (k, w) in fits.items():
        result = Identified(
            "hysteresis", "p", {"presliding": {}}, {"presliding": {}}, {},
            {"kinds": {"gms": {"gms": {"stiffnesses": k, "saturation_forces": w}}}}, [], None, [],
        )  # fmt: skip
        _cap_saturation(result, level, "the break-away", both_ways=True)
        _presliding_regime(result, level)
        gms = result.sections["kinds"]["gms"]["gms"]
        assert math.fsum(gms["saturation_forces"]) == pytest.approx(level), name
        expected = 2.0 * (level - w[0] - w[1]) / k[2]
        measured = result.values["presliding"]["presliding_displacement"]
        assert measured == pytest.approx(expected, rel=1e-9), name


def test_stribeck_fit_recovers_table_5_1_with_intervals_that_cover_it() -> None:
    rng = np.random.default_rng(3)
    v = np.geomspace(1e-4, 0.2, 12)
    f = stribeck_force(v, *TABLE_5_1.values()) + rng.normal(0.0, 0.05, v.size)
    fit = fit_stribeck(v, f)
    for name, value in TABLE_5_1.items():
        if name in ("coulomb", "static", "viscous"):
            assert fit.values[name] == pytest.approx(value, rel=0.01)
        assert abs(fit.values[name] - value) < 3.0 * fit.intervals[name]
    assert fit.rms < 0.1 and fit.residual < 0.01


def test_stribeck_fit_refuses_too_few_velocities() -> None:
    v = np.geomspace(1e-4, 0.2, 5)
    with pytest.raises(IdentificationError, match="at least 6 velocities"):
        fit_stribeck(v, stribeck_force(v, *TABLE_5_1.values()))


def _synthetic_map(velocities: list[float]) -> dict[str, np.ndarray]:
    """A record of the friction map's reference with the axis on it and the model's force."""
    ref = RunsReference(velocity_sweep(velocities, (-0.1, 0.15), settle_distance=1e-4), 2.0)
    t = np.arange(0.0, ref.duration, H)
    s = [ref.sample(k) for k in t]
    x = np.array([q.position for q in s])
    v = np.array([q.velocity for q in s])
    f = np.sign(v) * stribeck_force(v, *TABLE_5_1.values())
    return {"t": t, "x": x, "v": v, "a": np.array([q.acceleration for q in s]), "f": f}


def test_friction_map_refuses_one_direction_and_clipped_force() -> None:
    d = _synthetic_map(list(np.geomspace(1e-3, 0.2, 6)))
    one_way = np.where(d["v"] < 0.0, 0.0, d["v"])
    with pytest.raises(IdentificationError, match="both directions"):
        fit_friction_map(d["t"], d["x"], d["f"], one_way, d["a"])
    with pytest.raises(IdentificationError, match="clipped force"):
        fit_friction_map(d["t"], d["x"], np.clip(d["f"], -50, 50), d["v"], d["a"], commanded=d["f"])
    with pytest.raises(IdentificationError, match="no motion"):
        fit_friction_map(d["t"], np.zeros_like(d["x"]), d["f"], d["v"], d["a"])


def test_parameter_file_merges_into_its_own_plant_and_refuses_another_file(tmp_path: Path) -> None:
    out = tmp_path / "params.toml"
    curve = {"curve": {"positive": TABLE_5_1, "negative": TABLE_5_1}, "kinds": {"static": {}}}
    assert write_parameters(out, "hapticmaster-z", curve) == "wrote"
    lugre = {"kinds": {"lugre": {"lugre": {"sigma0": 1.0e6}}}}
    assert write_parameters(out, "hapticmaster-z", lugre) == "merged into"
    data = read_toml(out)
    assert data["curve"]["positive"] == TABLE_5_1 and set(data["kinds"]) == {"static", "lugre"}
    other = tmp_path / "notes.toml"
    other.write_text('title = "mine"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="not a compensator-parameter file"):
        write_parameters(other, "hapticmaster-z", curve)
    assert other.read_text(encoding="utf-8") == 'title = "mine"\n'
    with pytest.raises(ConfigError, match="plant 'hapticmaster-z'"):
        write_parameters(out, "hapticmaster-z-worn", curve)


def test_merging_into_a_parameter_file_keeps_its_comments(tmp_path: Path) -> None:
    """A user's notes in an identified file survive the next experiment's merge; what is
    merged is what merge_parameters gives (values replaced, tables merged, the rest kept)."""
    out = tmp_path / "params.toml"
    text = (
        '# HapticMaster in lab 2, identified 2026-12-01\nplant = "hapticmaster-z"\n\n'
        "[curve.positive]  # friction map of the morning\ncoulomb = 33.0\nstatic = 43.0\n"
        "viscous = 150.0\nstribeck_velocity = 0.0025\nshape = 0.7\n\n"
        "[kinds.static]\n\n[kinds.gms.gms]  # from the loop at 0 m\n"
        "stiffnesses = [1.0e7, 1.0e6]\nsaturation_forces = [20.0, 19.0]\nattraction = 1.0e4\n"
    )
    out.write_text(text, encoding="utf-8")
    before = read_toml(out)
    new = {"kinds": {"gms": {"gms": {"stiffnesses": [2.0e7, 9.0e5], "saturation_forces":
           [15.0, 24.0]}}, "lugre": {"lugre": {"sigma0": 1.5e6}}},
           "curve": {"negative": TABLE_5_1}}  # fmt: skip
    assert write_parameters(out, "hapticmaster-z", new) == "merged into"
    written = out.read_text(encoding="utf-8")
    for note in ("# HapticMaster in lab 2, identified 2026-12-01", "# friction map of the morning",
                 "# from the loop at 0 m"):  # fmt: skip
        assert note in written
    from hil.identify.params_file import merge_parameters

    assert read_toml(out) == merge_parameters(before, {"plant": "hapticmaster-z", **new})


def _gms_trial(tmp_path: Path, parameters: str) -> dict[str, object]:
    return {
        "name": "t", "plant": "hapticmaster-z", "reference": {"kind": "reversal"},
        "controller": {"kind": "hapticmaster-pd", "k": 3.16e5},
        "compensator": {"kind": "gms", "parameters": parameters},
    }  # fmt: skip


def test_a_trial_takes_its_compensator_parameters_from_a_file(tmp_path: Path) -> None:
    shipped = read_toml(COMPENSATOR_PRESETS.path("hapticmaster-z"))
    shipped["kinds"]["gms"]["gms"]["stiffnesses"] = [2.0e7, 1.0e6, 3.0e5, 6.0e4]
    write_parameters(tmp_path / "p.toml", "hapticmaster-z", shipped)
    spec = parse_trial(_gms_trial(tmp_path, "p.toml"), str(tmp_path / "trial.toml"))
    prepared = prepare_trial(spec, output=tmp_path / "x.mcap")
    assert prepared.spec.compensator["gms"]["stiffnesses"] == [2.0e7, 1.0e6, 3.0e5, 6.0e4]
    assert prepared.spec.compensator["positive"] == shipped["curve"]["positive"]
    sections = {k: v for k, v in shipped.items() if k != "plant"}
    write_parameters(tmp_path / "worn.toml", "hapticmaster-z-worn", sections)
    spec = parse_trial(_gms_trial(tmp_path, "worn.toml"), str(tmp_path / "trial.toml"))
    with pytest.warns(UserWarning, match=r"identified on plant 'hapticmaster-z-worn'.*"):
        prepare_trial(spec, output=tmp_path / "w.mcap")  # allowed, as on the worn plant
    (tmp_path / "q.toml").write_text('plant = "x"\n[kinds.static]\n', encoding="utf-8")
    spec = parse_trial(_gms_trial(tmp_path, "q.toml"), str(tmp_path / "trial.toml"))
    with pytest.raises(ConfigError, match=r"q\.toml.*kinds.*\[kinds\.gms\]"):
        prepare_trial(spec, output=tmp_path / "y.mcap")


def _variance(path: Path) -> float:
    pixels = image.imread(str(path))
    return float(pixels[..., :3].var())


Breakaway = tuple[Path, dict[str, object], Recording]


@pytest.fixture(scope="module")
def breakaway(tmp_path_factory: pytest.TempPathFactory) -> Breakaway:
    """One break-away position on the bus engine (the emulated drive's process, over CAN),
    the hysteresis probe's (0 m): the recording's path, the command's JSON, the recording read
    back (once: it is long)."""
    folder = tmp_path_factory.mktemp("identify")
    record = folder / "breakaway.mcap"
    result = CliRunner().invoke(
        cli,
        [
            "identify",
            "breakaway",
            "--positions",
            "0.0",
            "--record",
            str(record),
            "--json",
            "--plot",
            str(folder / "plots"),
        ],
    )
    assert result.exit_code == 0, result.output
    return record, json.loads(result.output), read_recording(record)


def test_breakaway_on_the_bus_gives_both_directions_in_the_document_band(
    breakaway: Breakaway,
) -> None:
    record, out, rec = breakaway
    values = out["values"]
    assert isinstance(values, dict)
    for side in ("positive", "negative"):  # 002: 35-45 N; the emulated spread ~38-47 N
        assert 35.0 <= values[side]["mean"] <= 48.0
    # each ramp slides 1 mm with the feedback off and coasts on: beyond the 1 mm following
    # error a trial resting at one position gets by default, which stopped it (and the
    # hysteresis probe) at the first cut; a break-away trial allows 3 mm
    assert 1.0e-3 < float(np.max(np.abs(rec.cycles["error"]))) < 3 * RAMP_STOP_DISTANCE
    picture = record.parent / "plots" / "breakaway.png"
    assert _variance(picture) > 1e-3
    # the resolution as a real drive gives it: its link's SDO uploads in the recorded frames
    from_frames = resolution_from_frames(rec.frames, 1)
    assert from_frames == pytest.approx(encoder_resolution(rec.metadata["plant"]), rel=1e-9)
    assert resolution_from_frames(rec.frames, 2) is None  # no other node on that bus


def test_fits_refuse_a_recording_they_cannot_identify_in_one_line(
    breakaway: Breakaway,
) -> None:
    record, _, rec = breakaway
    result = CliRunner().invoke(cli, ["identify", "frf", "--from", str(record)])
    assert result.exit_code == 1  # another experiment's recording, refused in one line
    assert result.output.strip().count("\n") == 0 and "Traceback" not in result.output
    assert f"{record}: a recording of the frf experiment" in result.output
    assert "got one with excitation 'ramps'" in result.output
    recorded = record_of(rec)
    for experiment in ("friction-map", "hysteresis"):
        with pytest.raises(IdentificationError, match=f"a recording of the {experiment} "):
            fit_record(experiment, recorded, "hapticmaster-z")
    fit_record("breakaway", recorded, "hapticmaster-z")  # its own experiment's fit reads it
    before = record.stat().st_size, record.stat().st_mtime_ns
    result = CliRunner().invoke(cli, ["identify", "hysteresis", "--from", str(record), "--out",
                                      str(record), "--overwrite"])  # fmt: skip
    assert result.exit_code == 2 and "a .toml file" in result.output
    assert (record.stat().st_size, record.stat().st_mtime_ns) == before  # the recording kept
    result = CliRunner().invoke(cli, ["identify", "breakaway", "--from", str(record), "--out",
                                      str(record.parent / "p.toml")])  # fmt: skip
    assert result.exit_code == 2 and "identifies no compensator parameter" in result.output


def test_break_away_trials_allow_the_ramps_slide_within_the_position_limits() -> None:
    """3 mm of following error for the ramp's slide and coast (the trial's default, from its
    ramps' travel with the feedback off), but no more than half the margin from the rests to
    the position limits (the supervisor's rule: the other half is for the stop), and a
    [limits] following_error of the trial file wins."""
    base = {"name": "b", "plant": "hapticmaster-z", "reference": {"kind": "reversal"},
            "controller": {"kind": "hapticmaster-pd", "k": 3.16e5},
            "position_limits": [-0.05, 0.05]}  # fmt: skip
    spec = parse_trial(base, "base.toml")

    def following(experiment: str, setup: Setup) -> float:
        return float(
            prepare_trial(experiment_trial(experiment, setup)).spec.limits["following_error"]
        )

    setup = Setup(base=spec, options={"positions": [0.0]})
    assert following("breakaway", setup) == pytest.approx(3 * RAMP_STOP_DISTANCE)
    near = Setup(base=spec, options={"positions": [0.046]})  # 4 mm from the limit
    assert following("breakaway", near) == pytest.approx(2e-3)
    probe = Setup(base=spec, options={"positions": [-0.047]})  # the hysteresis probe's rest
    assert following("hysteresis-probe", probe) == pytest.approx(1.5e-3)
    given = parse_trial({**base, "limits": {"following_error": 5e-3}}, "base.toml")
    setup = Setup(base=given, options={"positions": [0.046]})
    assert following("breakaway", setup) == 5e-3


def test_the_loop_and_the_presliding_chirp_are_taken_with_the_axis_held_until_then() -> None:
    """Neither leaves the axis to itself (a vertical one would fall): the base trial's
    controller holds it at the rest (the hysteresis at --positions X, its probe there too), the
    excitation's window is the only time the feedback is off, and it starts after the move and
    a settle."""
    from hil.control.excitation import build_excitation
    from hil.reference.constant_velocity import position_holds

    setup = Setup(options={"positions": [0.05], "amplitude": 30.0})
    loop = experiment_trial("hysteresis", setup)
    probe = experiment_trial("hysteresis-probe", setup)
    chirp = experiment_trial("frf-presliding", Setup())
    for spec in (loop, probe, chirp):
        assert spec.controller_kind == "hapticmaster-pd"
    assert loop.reference["positions"] == [0.05] == probe.reference["positions"]
    _, arrival = position_holds([0.05], 1.0)
    window = build_excitation("presliding", loop.excitation, "loop").open_windows
    assert window[0][0] > arrival[0] > 1.0  # the move to 5 cm first, then the loop
    assert build_excitation("chirp", chirp.excitation, "chirp").open_windows[0][0] > 0.0
    with pytest.raises(IdentificationError, match="one position for hysteresis"):
        experiment_trial("hysteresis", Setup(options={"positions": [0.0, 0.05]}))


def test_a_hysteresis_loop_that_slides_is_refused_with_the_option_to_change(
    tmp_path: Path,
) -> None:
    """Beyond break-away (35-45 N) the loop's force slides the axis with the feedback off:
    the supervision stops it on the following error, and the error says what to change (the
    amplitude, not the limit); the recording stays."""
    record = tmp_path / "slid.mcap"
    result = CliRunner().invoke(cli, ["identify", "hysteresis", "--engine", "direct",
                                      "--amplitude", "55", "--record", str(record)])  # fmt: skip
    assert result.exit_code == 1, result.output
    assert result.output.strip().count("\n") == 0 and "Traceback" not in result.output
    assert "limits.following_error" in result.output  # the trip as it was
    assert "slid under the loop's 55 N" in result.output and "lower --amplitude" in result.output
    assert record.stat().st_size > 0


def test_rigid_body_from_a_csv_recovers_the_body_and_refuses_a_negative_damper(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 10.0, 1e-3)
    x = 0.05 * np.sin(2.0 * np.pi * 0.5 * t) + 0.02 * np.sin(2.0 * np.pi * 1.3 * t)
    v = np.gradient(x, t)
    a = np.gradient(v, t)
    f = 22.0 * a + 150.0 * v + 33.0 * np.sign(v) + 1.0 + rng.normal(0.0, 0.2, t.size)
    csv = tmp_path / "record.csv"
    np.savetxt(csv, np.c_[t, x, f], delimiter=",", header="time,pos,force", comments="")
    result = CliRunner().invoke(
        cli,
        [
            "identify",
            "rigid-body",
            "--from",
            str(csv),
            "--time",
            "time",
            "--position",
            "pos",
            "--force",
            "force",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    body = json.loads(result.output)["values"]["rigid_body"]
    assert body["mass"] == pytest.approx(22.0, rel=0.02)
    assert body["viscous"] == pytest.approx(150.0, rel=0.02)
    assert body["coulomb"] == pytest.approx(33.0, rel=0.02)
    assert "hardly accelerates" not in result.output
    # a slow motion (0.2 m/s^2 at most: m a 4 N beside 33 N of Coulomb friction) is said to
    # hardly excite the mass; its estimate is not trusted for its small interval
    xs = 0.05 * np.sin(2.0 * np.pi * 0.3 * t)
    vs = np.gradient(xs, t)
    fs = 22.0 * np.gradient(vs, t) + 150.0 * vs + 33.0 * np.sign(vs) + rng.normal(0.0, 0.2, t.size)
    slow = tmp_path / "slow.csv"
    np.savetxt(slow, np.c_[t, xs, fs], delimiter=",", header="time,pos,force", comments="")
    result = CliRunner().invoke(cli, ["identify", "rigid-body", "--from", str(slow), "--time",
                                      "time", "--position", "pos", "--force", "force"])  # fmt: skip
    assert result.exit_code == 0 and "the record hardly accelerates the body" in result.output
    result = CliRunner().invoke(cli, ["identify", "rigid-body", "--from", str(csv)])
    assert result.exit_code == 2 and "--time, --position and --force" in result.output
    # a record no body makes: a negative damper (as the least squares gives on records that
    # do not excite a body, a break-away's ramps and slips at 0.02 m): refused, in one line
    f = 22.0 * a - 150.0 * v + 33.0 * np.sign(v) + rng.normal(0.0, 0.2, t.size)
    np.savetxt(csv, np.c_[t, x, f], delimiter=",", header="time,pos,force", comments="")
    result = CliRunner().invoke(cli, ["identify", "rigid-body", "--from", str(csv), "--time",
                                      "time", "--position", "pos", "--force", "force"])  # fmt: skip
    assert result.exit_code == 1, result.output
    assert "viscous -" in result.output and "a record that excites them" in result.output
    assert result.output.strip().count("\n") == 0 and "Traceback" not in result.output


def test_rigid_body_by_default_accelerates_the_emulated_body_and_measures_its_mass(
    tmp_path: Path,
) -> None:
    """The default motion (a 1.3 Hz sine of 25 mm, 1.6 m/s^2) under 002's PD on the emulated
    HapticMaster: the whole moving mass (rotor 12.33 kg + screw 0.76 kg + carriage 9 kg) and
    the friction's viscous and Coulomb levels (002 Table 5.1: 150 / 140 N s/m, 33 / 32.3 N;
    the friction's variation over the sine's 0-50 mm moves both by a few per cent). 002's
    reversal (0.1 m/s^2) gave 9.5 kg."""
    result = identify("rigid-body", Setup(), engine="direct", output=tmp_path / "rb.mcap")
    body = result.values["rigid_body"]
    assert body["mass"] == pytest.approx(22.09, rel=0.05)
    assert 140.0 <= body["viscous"] <= 160.0
    assert body["coulomb"] == pytest.approx(32.65, rel=0.06)
    assert result.values["excitation"]["inertia_share"] > 0.2
    assert not any("hardly accelerates" in n for n in result.notes)


def test_rigid_body_runs_a_trial_files_csv_reference_from_any_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A --trial whose reference is a CSV relative to the trial file (as hil run reads it):
    the rigid-body trial runs that profile, from whatever folder hil identify is called."""
    folder = tmp_path / "trials"
    folder.mkdir()
    t = np.linspace(0.0, 2.0, 201)
    np.savetxt(folder / "profile.csv", np.c_[t, 0.01 * (1.0 - np.cos(np.pi * t))],
               delimiter=",", header="time,position", comments="")  # fmt: skip
    (folder / "rb.toml").write_text(
        'name = "rb"\nplant = "hapticmaster-z"\nposition_limits = [-0.1, 0.15]\n'
        '[controller]\nkind = "hapticmaster-pd"\nk = 3.16e5\nf_zero = 8.0\n'
        'f_pole = 500.0\nderivative = "tacho"\n[reference]\nkind = "csv"\n'
        'path = "profile.csv"\n',
        encoding="utf-8",
    )
    monkeypatch.chdir(tmp_path)
    from hil.trial.spec import load_trial

    spec = experiment_trial("rigid-body", Setup(base=load_trial(str(folder / "rb.toml"))))
    reference = prepare_trial(spec, output=tmp_path / "rb.mcap").reference
    assert reference.duration == pytest.approx(2.0)
    assert reference.sample(1.0).position == pytest.approx(0.02, rel=1e-3)


def test_an_existing_recording_is_kept_and_the_refusal_names_overwrite(tmp_path: Path) -> None:
    """hil identify replaces a recording with --overwrite (its --force is a CSV column): the
    refusal says so, and the file is left as it was."""
    kept = tmp_path / "rb.mcap"
    kept.write_bytes(b"an earlier recording")
    result = CliRunner().invoke(cli, ["identify", "rigid-body", "--engine", "direct", "--record",
                                      str(kept)])  # fmt: skip
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert f"{kept}: exists; use --overwrite" in result.output and "--force" not in result.output
    assert kept.read_bytes() == b"an earlier recording"
    # the recording beside it (frf's presliding one, the hysteresis probe's) counts too, and
    # is said before any trial runs: none is written
    for experiment, beside in (("frf", "-presliding"), ("hysteresis", "-breakaway")):
        second = tmp_path / f"{experiment}{beside}.mcap"
        second.write_bytes(b"an earlier one")
        first = tmp_path / f"{experiment}.mcap"
        result = CliRunner().invoke(cli, ["identify", experiment, "--engine", "direct",
                                          "--record", str(first)])  # fmt: skip
        assert result.exit_code == 1 and f"{second}: exists; use --overwrite" in result.output
        assert not first.exists() and second.read_bytes() == b"an earlier one"


def test_a_refused_out_is_said_before_the_experiment_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import hil.identify.experiments as experiments

    def must_not_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("the experiment ran before --out was checked")

    monkeypatch.setattr(experiments, "identify", must_not_run)
    other = tmp_path / "ballscrew.toml"
    other.write_text('plant = "ballscrew-x"\n[kinds.static]\n', encoding="utf-8")
    result = CliRunner().invoke(cli, ["identify", "friction-map", "--engine", "direct", "--out",
                                      str(other)])  # fmt: skip
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert f"{other}" in result.output and "plant 'ballscrew-x'" in result.output
    assert other.read_text(encoding="utf-8") == 'plant = "ballscrew-x"\n[kinds.static]\n'
