"""Issue 13, the XY circle of 001 (Rafan et al., "Contour error analysis of precise positioning
for ball screw driven stage using friction model feedforward", 2015): two axes, one cycle, the
contour metrics, and 001's matrix on the direct engine (shortened)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from drive_emulator.direct_drive import DirectDrive
from drive_emulator.presets import load_preset
from hil.analysis.compare import comparison_row
from hil.analysis.contour import contour_metrics, recording_contour
from hil.analysis.report import analyze, analyze_axes
from hil.bus.load import BusLoadWarning
from hil.cli.main import cli
from hil.recording import read_recording
from hil.recording.in_memory import recording_of
from hil.recording.reader import Recording
from hil.recording.schemas import CYCLE_TOPIC, ControllerCycle
from hil.sweep.matrix import MatrixResult
from hil.sweep.xy_matrix import (
    STRATEGIES,
    XY_ROWS,
    check_xy,
    glitches_um,
    rmse_um,
    xy_json,
    xy_table,
)
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.runner import run_trial
from hil.trial.spec import DobSpec, TrialSpec, load_trial
from kernel.errors import ConfigError
from protocols import codec
from protocols.cia402 import PowerState

FRICTIONLESS = """name = "xy-frictionless"
plant = "xy-stage"
seed = 2
[reference]
kind = "circle"
radius = 0.002
feed = 0.004
revolutions = 1.0
start_angle_deg = 45.0
ramp = 0.1
[plant_overrides]
"friction.rolling.amplitude_torque" = 1.0e-9  # N m: 0.5 uN at the nut (it must be > 0)
"motor.viscous" = 0.0
"transmission.load_viscous" = 0.0
[axes.x.controller]
kind = "pid"
amplifier_gain = 151454.0
kp = 1205.1
ki = 1.2051
kd = 6.0257
derivative_filter_hz = 500.0
[axes.x.feedforward]
mass = {mass_x}
[axes.y.controller]
kind = "pid"
amplifier_gain = 130160.0
kp = 1320.0
ki = 0.8248
kd = 6.805
derivative_filter_hz = 500.0
[axes.y.feedforward]
mass = {mass_y}
"""


def _reflected_mass(axis: str) -> float:
    """J / r^2 + m of an xy-stage axis [kg] (r = lead / 2 pi)."""
    a = load_preset("xy-stage").axis(axis)
    r = a.transmission.lead / (2.0 * math.pi)
    return a.motor.rotor_inertia / r**2 + a.transmission.load_mass


@pytest.mark.filterwarnings("ignore::hil.bus.load.BusLoadWarning")  # 95 %: see below
def test_a_pure_circle_on_frictionless_axes_is_round_to_the_encoder_resolution(
    tmp_path: Path,
) -> None:
    """No friction, no viscous drag, the inertia fed forward with the true masses: the 2 mm
    circle at 4 mm/s (every quadrant) is traced within the linear scale's 100 nm."""
    path = tmp_path / "round.toml"
    text = FRICTIONLESS.format(mass_x=_reflected_mass("x"), mass_y=_reflected_mass("y"))
    path.write_text(text, encoding="utf-8")
    run = run_direct(prepare_trial(load_trial(str(path)), output=tmp_path / "r.mcap"))
    assert run.result.aborted == "" and run.result.cycles == run.result.planned_cycles
    contour = recording_contour(run.recording)
    assert contour is not None
    resolution = load_preset("xy-stage").axis("x").encoder.linear_scale_resolution
    assert contour.radius == pytest.approx(0.002, rel=1e-12)
    assert all(g is not None for g in contour.glitches)
    assert contour.peak < resolution
    assert contour.circular_deviation < 2.0 * resolution


def _synthetic(offset: float, radius: float = 0.03) -> tuple[np.ndarray, ...]:
    theta = np.radians(np.arange(-10.0, 370.0, 0.25))  # every reversal angle is a sample
    xr, yr = radius * np.cos(theta) - radius, radius * np.sin(theta)
    return xr, yr, xr + offset, yr.copy()


def test_a_known_radial_offset_of_one_axis_shows_up_exactly() -> None:
    """X measured 3 um beyond its reference: the radial error is +3 um at 0 deg and -3 um at
    180 deg (its glitches), about 0.26 um at 90 and 270 (3 um cos 85 deg); the measured path
    is still a circle (ISO 230-4 G: 0); F spans -3 .. +3 um;
    the RMSE is that of the exact radial errors."""
    d = 3e-6
    xr, yr, x, y = _synthetic(d)
    cycles = []
    for k, values in enumerate(zip(xr, yr, x, y, strict=True)):
        for node, (ref, pos) in ((1, values[::2]), (2, values[1::2])):
            record = ControllerCycle(
                cycle=k, t=k * 1e-3, ref_position=float(ref), ref_velocity=0.0,
                ref_acceleration=0.0, position=float(pos), velocity=0.0,
                error=float(ref - pos), velocity_error=0.0, u_inertia=0.0, u_friction=0.0,
                u_feedback=0.0, u_extra=0.0, u_total=0.0, u_sent=0.0, fresh=True,
                node_id=node,
            )  # fmt: skip
            cycles.append((k, record))
    recording = recording_of(Path("synthetic.mcap"), {}, {CYCLE_TOPIC: cycles})
    metrics = recording_contour(recording)
    assert metrics is not None
    assert metrics == contour_metrics(xr, yr, x, y)
    exact = np.hypot(x - (-0.03), y) - 0.03
    g0, g90, g180, g270 = metrics.glitches
    assert g0 == pytest.approx(d, abs=1e-15) and g180 == pytest.approx(d, abs=1e-15)
    assert g90 == pytest.approx(d * math.cos(math.radians(85.0)), rel=2e-3)
    assert g270 == pytest.approx(g90, rel=2e-3)  # the window edge sample: 85 or 275.0000001 deg
    assert metrics.rmse == pytest.approx(float(np.sqrt(np.mean(exact**2))), rel=1e-9)
    assert metrics.radial_deviation_max == pytest.approx(d, abs=1e-15)
    assert metrics.radial_deviation_min == pytest.approx(-d, abs=1e-15)
    assert metrics.radial_deviation_range == pytest.approx(2 * d, abs=1e-15)
    assert metrics.circular_deviation < 1e-12  # a shifted circle is still round
    assert metrics.centre == pytest.approx((-0.03, 0.0), abs=1e-15)


ARC = {"start_angle_deg": -7.0, "revolutions": 14.0 / 360.0, "ramp": 0.2}
"""The test's shortened matrix: a 14 deg arc over the reversal of X at 0 deg (the +-5 deg
window and 2 deg before it, in which X, starting from rest, travels 0.11 mm: ten times the
rolling friction's pre-sliding displacement)."""


def _arc(spec: TrialSpec) -> TrialSpec:
    return spec.with_overrides(reference={**spec.reference, **ARC})


STRATEGY_NAMES = tuple(STRATEGIES.values())
"""no feedforward, static, GMS, static+GMS."""


def _friction_lag(axis: str, trial: TrialSpec) -> float:
    """A0 / (A Kp) [m]: the lag at which the PD of ``trial``'s ``axis`` holds the plant's
    rolling friction A0 [N at the nut], the glitch of a reversal without
    feedforward when the integral action (Kp / Ki = 1000 s) has not had time to act."""
    rolling = load_preset("xy-stage").axis(axis).friction.rolling
    assert rolling is not None
    friction = rolling.amplitude
    controller = next(a.controller for a in trial.axes if a.name == axis)
    return friction / (float(controller["amplifier_gain"]) * float(controller["kp"]))


@pytest.mark.filterwarnings("ignore::hil.bus.load.BusLoadWarning")  # 95 %: the lockstep test's
def test_the_matrix_on_the_direct_engine_shows_what_this_plant_does_of_001s_findings() -> None:
    """001's 12 trials on 14 deg arcs over the 0 deg reversal (X), on the direct engine; each
    trial's figures are its 0 deg glitch and the arc's contour RMSE. What holds on this plant
    (the README's XY section has the whole matrix): without feedforward the glitch is the
    friction lag A0 / (A Kp) = 6.97 um at every feed (so within x3 of 001's 3.08 um, but not
    growing with feed as 001's does: the feeds differ by nanometres); every feedforward
    reduces it, GMS most (the plant's friction is a pre-sliding hysteresis that GMS follows
    through the reversal; static feedforward switches at once), so 001's "static reduces them
    most" fails; static feedforward cuts the same share at every feed; and it cuts the contour
    RMSE (the lag wherever an axis slides) far more than the glitch, unlike 001."""
    results = []
    for row in XY_ROWS:
        run = run_direct(prepare_trial(_arc(load_trial(row.trial))))
        contour = recording_contour(run.recording)
        assert run.result.aborted == "" and contour is not None
        assert [g is not None for g in contour.glitches] == [True, False, False, False]
        measured = comparison_row(run.recording)
        metrics = {"contour": contour.as_dict()}
        results.append(MatrixResult(row, measured, run.result.wall_time, metrics=metrics))
    print(xy_table(results))
    checks = {c.statement.split(" (")[0]: c.holds for c in check_xy(results)}
    for statement, holds in checks.items():
        print("holds" if holds else "FAILS", statement)
    glitch = {(r.row.experiment, r.row.strategy): glitches_um(r)[0] for r in results}
    rmse = {(r.row.experiment, r.row.strategy): rmse_um(r) for r in results}
    lag = _friction_lag("x", load_trial(XY_ROWS[0].trial)) * 1e6
    feeds = sorted({r.row.experiment for r in results})
    for feed in feeds:
        none, static, gms, both = (glitch[feed, s] for s in STRATEGY_NAMES)
        assert none == pytest.approx(lag, rel=0.01), feed
        assert gms < min(static, both) and max(static, both) < none, feed
        assert rmse[feed, "static"] < 0.2 * rmse[feed, "no feedforward"], feed
    reduction = [1.0 - glitch[f, "static"] / glitch[f, "no feedforward"] for f in feeds]
    assert max(reduction) - min(reduction) < 0.01
    magnitude = [h for s, h in checks.items() if s.startswith("2 mm/s no feedforward, 0°")]
    assert magnitude == [True]
    ours, theirs = xy_json(results[0])  # hil reproduce xy --json: SI, None off the arc
    assert ours["glitch_0_deg_m"] == pytest.approx(glitch["2 mm/s", "no feedforward"] * 1e-6)
    assert ours["glitch_90_deg_m"] is None and theirs["glitch_90_deg_m"] == 1.81e-6
    assert ours["contour_rmse_m"] == pytest.approx(rmse["2 mm/s", "no feedforward"] * 1e-6)
    for feed in feeds:
        assert not checks[f"{feed}: static feedforward reduces the glitches most"]
    assert not checks["the contour RMSE changes far less than the glitches"]
    # not asserted: "grows with feed" and "the reduction is largest at the lowest feed" come
    # out of differences of a few nm (the encoder resolves 11.4 nm), either way


BUS_START_UP_LOOKS = 8
"""How often the bus runner asks for a stop in the start-up of a two-node trial (after the
bus, before each node's connect, configure and enable, and after the enables)."""


class _StopAfter:
    """A stop request (Ctrl-C: the CLI's :class:`hil.stop.StopFlag`) that is set once the
    cycle loop has asked ``cycles`` times, i.e. after that many cycles (``start_up``: the looks
    of the runner's start-up before them)."""

    def __init__(self, cycles: int, start_up: int = BUS_START_UP_LOOKS) -> None:
        self.left = cycles + start_up

    def is_set(self) -> bool:
        self.left -= 1
        return self.left < 0


def _after_the_cycles(rec: Recording, can_id: int) -> list[bytes]:
    """The data of the frames with ``can_id`` recorded after the cycles (cycle index -1)."""
    frames = rec.frames
    ends = np.flatnonzero(frames["id"] == 0x080)[-1]  # the last SYNC
    return [
        bytes(d)
        for i, (d, c) in enumerate(zip(frames["data"], frames["id"], strict=True))
        if c == can_id and i > ends
    ]


def _statusword(rec: Recording, node: int) -> PowerState:
    """The power state of the last statusword ``node`` sent (compact plan: event TPDO2)."""
    data = [bytes(d) for d, c in zip(rec.frames["data"], rec.frames["id"], strict=True)]
    last = [d for d, c in zip(data, rec.frames["id"], strict=True) if c == 0x280 + node][-1]
    return PowerState.from_statusword(int.from_bytes(last[:2], "little"))


def _assert_disabled(rec: Recording, node: int, state: PowerState) -> None:
    """On the way out ``node`` got zero torque (RPDO1), the controlword shutdown 0x6040 :=
    0x0006 by SDO (confirmed) and NMT pre-operational, and its last statusword says ``state``
    (ready to switch on: the power stage off; a faulted drive stays faulted, in FAULT or still
    braking in its fault reaction when the master left) when one came after the cycles."""
    assert b"\x00\x00" in _after_the_cycles(rec, 0x200 + node), node
    shutdown = bytes.fromhex("2b 40 60 00 06 00 00 00")
    requests = _after_the_cycles(rec, 0x600 + node)
    assert shutdown in requests, node
    assert bytes.fromhex("60 40 60 00 00 00 00 00") in _after_the_cycles(rec, 0x580 + node)
    nmt = [codec.decode_nmt(d) for d in _after_the_cycles(rec, 0x000)]
    assert (codec.NmtCommand.ENTER_PRE_OPERATIONAL, node) in nmt
    if state is PowerState.FAULT:
        faulted = (PowerState.FAULT, PowerState.FAULT_REACTION_ACTIVE)
        assert _statusword(rec, node) in faulted, node
    elif _after_the_cycles(rec, 0x280 + node):
        assert _statusword(rec, node) is state, node
    # else the drive went pre-operational before its event TPDO of the new state was sent
    # (CiA 301: no PDO in pre-operational; a race on a loaded host): the shutdown it
    # confirmed above is the evidence


BOTH_NODES_LOAD = r"475 bit a cycle .* at 2000 Hz is 95\.00%"
"""The compact plan's two nodes (SYNC, 2 x RPDO1 of 2 bytes, 2 x TPDO1 of 8 bytes, with
worst-case stuffing) at 001's 2000 Hz: it fits, with the warning above 80 %."""


def test_two_nodes_in_lockstep_record_one_cycle_and_stop_together(
    tmp_path: Path, direct_drives: list[DirectDrive]
) -> None:
    """001's circle on the bus, both drives of the xy-stage in one emulated drive process:
    each cycle puts one SYNC, both RPDOs and both TPDOs on the record; both drives' truths are
    recorded and each is its own axis; a stop request (Ctrl-C) after 240 cycles, and a
    position-limit fault of node 2 (Y climbs past +20 um; X moves away from its limits), each
    end with both drives at zero torque and disabled."""
    spec = load_trial("xy-circle-4mmps-none").with_overrides(duration=0.3)
    with pytest.warns(BusLoadWarning, match=BOTH_NODES_LOAD):
        stopped = run_trial(spec, output=tmp_path / "stop.mcap", stop=_StopAfter(240))
    assert (stopped.cycles, stopped.aborted, stopped.lost_feedback) == (240, "", 0)
    rec = read_recording(tmp_path / "stop.mcap")
    ids, direction, cycle_of = rec.frames["id"], rec.frames["direction"], rec.frames["cycle"]
    every = list(range(240))
    for can_id, way in ((0x080, "tx"), (0x201, "tx"), (0x202, "tx"), (0x181, "rx"), (0x182, "rx")):
        mine = (ids == can_id) & (cycle_of >= 0)
        assert set(direction[mine].tolist()) == {way}
        assert sorted(cycle_of[mine].tolist()) == every, hex(can_id)
    assert int(np.sum((ids == 0x080) & (cycle_of < 0))) == 0  # no SYNC after the stop
    truth, cycles = rec.truth, rec.cycles
    count = {"x": 0.0, "y": 0.0}
    for node, axis in ((1, "x"), (2, "y")):
        a = load_preset("xy-stage").axis(axis)
        count[axis] = a.transmission.lead / a.encoder.counts_per_rev
        mine, ours = truth["node_id"] == node, cycles["node_id"] == node
        assert truth["cycle"][mine].tolist() == cycles["cycle"][ours].tolist() == every
        error = truth["motor_position"][mine] - cycles["position"][ours]
        assert float(np.max(np.abs(error))) < 3 * count[axis], axis
        _assert_disabled(rec, node, PowerState.READY_TO_SWITCH_ON)
    x, y = (cycles["position"][cycles["node_id"] == n][-1] for n in (1, 2))
    assert x < -20 * count["x"] and y > 20 * count["y"]  # from 45 deg: X back, Y forward

    limits = (-0.01, 20e-6)
    with pytest.warns(BusLoadWarning, match=BOTH_NODES_LOAD):
        faulted = run_trial(
            spec.with_overrides(duration=0.5, position_limits=limits),
            output=tmp_path / "fault.mcap",
        )
    assert faulted.aborted.startswith("node 2: drive faulted") and "EMCY 0x8612" in faulted.aborted
    assert 0 < faulted.cycles < faulted.planned_cycles
    rec = read_recording(tmp_path / "fault.mcap")
    _assert_disabled(rec, 1, PowerState.READY_TO_SWITCH_ON)
    _assert_disabled(rec, 2, PowerState.FAULT)
    with pytest.warns(BusLoadWarning, match=BOTH_NODES_LOAD):
        direct = run_direct(
            prepare_trial(spec.with_overrides(duration=0.5, position_limits=limits)), truth=True
        )
    assert direct.result.aborted.startswith("node 2: drive faulted")
    # as on the bus: X quick-stops, Y brakes in its fault reaction on the cycles that follow
    x_states = [e.message for e in direct.recording.log if e.name == "node 1"]
    assert any("-> QUICK_STOP_ACTIVE" in m for m in x_states), x_states
    y_direct = direct.recording.truth["node_id"] == 2
    reacting = direct.recording.truth["cycle"][y_direct] >= direct.result.cycles
    torque = direct.recording.truth["commanded_torque"][y_direct][reacting]
    assert np.any(torque * direct.recording.truth["motor_velocity"][y_direct][reacting] < 0.0)
    states = [(d.node_id, d.power_state) for d in direct_drives]  # the direct engine's way out
    # node 2's fault reaction ran to its end on the cycles after the fault: FAULT
    assert states == [(1, PowerState.READY_TO_SWITCH_ON), (2, PowerState.FAULT)]
    assert direct.result.cycles <= faulted.cycles <= direct.result.cycles + 1  # see test_direct
    y_truth = rec.truth["node_id"] == 2
    after = rec.truth["cycle"][y_truth] >= faulted.cycles - 1  # from the cycle that faulted
    # the fault reaction brakes: its torque against Y's motion, from 0x6085 (how many of its
    # cycles the bus shows before the master leaves depends on the host's timing)
    torque = rec.truth["commanded_torque"][y_truth][after]
    assert np.any(torque * rec.truth["motor_velocity"][y_truth][after] < 0.0)
    assert float(np.max(rec.truth["load_position"][y_truth])) > limits[1] - 1e-6


def test_a_two_axis_trial_refuses_what_would_apply_to_no_axis() -> None:
    """hil run's --controller, --compensator, --parameters and --dob set the top level, which
    a trial of [axes.NAME] tables only shows its first axis under: refused, one line each."""
    spec = load_trial("xy-circle-2mmps-static")
    for changes, key in (
        ({"controller_kind": "pd"}, "controller"),
        ({"compensator_kind": "gms"}, "compensator"),
        ({"compensator_parameters": Path("identified.toml")}, "compensator"),
        ({"dob": DobSpec(100.0)}, "dob"),
    ):
        with pytest.raises(ConfigError, match=rf"'{key}': (one per axis|no disturbance)"):
            prepare_trial(spec.with_overrides(**changes))
    args = ["run", "xy-circle-2mmps-static", "--engine", "direct", "--compensator", "none"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code != 0
    assert "with --compensator none: 'compensator': one per axis" in result.output
    assert len(result.output.strip().splitlines()) == 1


@pytest.mark.filterwarnings("ignore::hil.bus.load.BusLoadWarning")  # 95 %: see above
def test_the_report_of_a_two_axis_recording_counts_each_cycle_once() -> None:
    """Two axes record two controller cycles a cycle: the report (its first axis') counts
    the cycles the trial ran, and a lockstep trial's bus load is over their simulated time
    (cycles x period), the same figures as the first axis' own report."""
    spec = load_trial("xy-circle-4mmps-none").with_overrides(duration=0.05)
    run = run_direct(prepare_trial(spec))
    assert len(run.recording.cycles) == 2 * run.result.cycles
    report = analyze(run.recording)
    assert report.integrity.cycles == run.result.cycles
    assert report.bus.duration_s == pytest.approx(run.result.cycles / run.result.rate)
    first = analyze_axes(run.recording)[1]
    assert report.as_dict() == first.as_dict()


def test_the_circles_velocity_and_acceleration_are_the_derivatives_of_its_position() -> None:
    """Through both ramps and the cruise, each axis' velocity and acceleration are the
    central differences of its position and velocity (to the step's h^2), at rest at both
    ends, and the path stays on the circle about its centre."""
    from hil.reference.circle import CirclePath

    path = CirclePath(0.002, 0.004, revolutions=0.6, start_angle=math.radians(30.0), ramp=0.2)
    h = 1e-5
    for axis in (path.axis(0), path.axis(1)):
        for t in np.linspace(0.0, path.duration, 97)[1:-1]:
            before, now, after = (axis.sample(float(t) + d) for d in (-h, 0.0, h))
            assert now.velocity == pytest.approx(
                (after.position - before.position) / (2 * h), abs=1e-9
            ), t
            assert now.acceleration == pytest.approx(
                (after.velocity - before.velocity) / (2 * h), abs=1e-7
            ), t
        for t in (0.0, path.duration):
            assert (axis.sample(t).velocity, axis.sample(t).acceleration) == (0.0, 0.0)
    for t in np.linspace(0.0, path.duration, 31):
        x, y = path.axis(0).sample(float(t)).position, path.axis(1).sample(float(t)).position
        assert math.hypot(x - path.centre[0], y - path.centre[1]) == pytest.approx(0.002)


@pytest.mark.filterwarnings("ignore::hil.bus.load.BusLoadWarning")  # 95 %: see above
def test_the_circle_is_x_cosine_y_sine_whatever_order_the_file_gives_the_axes(
    tmp_path: Path,
) -> None:
    """001: X cosine, Y sine. A trial file with [axes.y] before [axes.x] drives the same
    circle (the components go by node-id order, X = node 1), not its mirror image."""
    from hil.trial.spec import trial_path

    text = trial_path("xy-circle-2mmps-none").read_text(encoding="utf-8")
    head, _, tables = text.partition("[axes.x.")
    x_part, _, y_part = ("[axes.x." + tables).partition("[axes.y.")
    swapped = tmp_path / "yx.toml"
    swapped.write_text(head + "[axes.y." + y_part + "\n" + x_part, encoding="utf-8")
    assert swapped.read_text(encoding="utf-8").index("[axes.y.") < swapped.read_text(
        encoding="utf-8"
    ).index("[axes.x.")
    shipped = prepare_trial(load_trial("xy-circle-2mmps-none"))
    mirrored = prepare_trial(load_trial(str(swapped)))
    for t in (0.0, 3.0, 17.0, 40.0):
        ours = {a.spec.node_id: a.reference.sample(t).position for a in mirrored.axis_trials()}
        theirs = {a.spec.node_id: a.reference.sample(t).position for a in shipped.axis_trials()}
        assert ours == theirs, t
    assert {a.spec.node_id: a.spec.axis for a in mirrored.axis_trials()} == {1: "x", 2: "y"}
    # real drives without node ids take theirs from the file's order (y is node 1 here): the
    # components still go by name
    from dataclasses import replace

    from hil.trial.spec import BusSpec

    real = replace(
        load_trial(str(swapped)), bus=BusSpec("udp_loopback", "239.0.0.1", 1_000_000, 43000),
        rate=2000.0, limits={"velocity": 0.05, "following_error": 1e-3, "force_slew": 1e6},
    )  # fmt: skip
    on_the_bus = prepare_trial(real).axis_trials()
    assert {a.spec.node_id: a.spec.axis for a in on_the_bus} == {1: "y", 2: "x"}
    by_name = {a.spec.axis: a.reference.sample(3.0).position for a in on_the_bus}
    assert by_name == {a.spec.axis: a.reference.sample(3.0).position for a in shipped.axis_trials()}
