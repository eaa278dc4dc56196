"""The direct engine against the lockstep engine: the same trial and seed give the same
controller cycles and the same plant truth, bit for bit, on one trial of each plant (the
HapticMaster of 002, the ball screw of 000, the XY stage of 001). In the lockstep engine the
controller and the emulated drive are two processes talking CiA 402 over CAN; in the direct
engine the same code runs in one process without a bus."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from drive_emulator.direct_drive import DirectDrive
from hil.analysis.report import analyze
from hil.cli.main import cli
from hil.link.mode import Mode
from hil.recording import read_recording
from hil.recording.reader import LOG_TIME, Recording, Table
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.runner import run_trial
from hil.trial.spec import load_trial
from kernel.errors import ConfigError

DURATION = 0.6
"""[s] long enough for the compensators' state and the tacho offset estimate to matter, short
enough for a lockstep trial per plant in the suite: what equal means does not depend on length."""

TRIALS = [
    "hapticmaster-pid-gms",  # 002: integrator and GMS state (the document matrices run direct)
    "ballscrew-x-pid-sinc",  # 000: PTC feedforward, DOB and sinc compensator
    "xy-circle-2mmps-static-gms",  # two axes: both drives in one cycle, a compensator each
]


def _assert_tables_equal(a: Table, b: Table) -> None:
    assert a.names == b.names
    assert len(a) == len(b) > 0
    for name in a.names:
        if name == LOG_TIME:
            continue  # when each was written, wall clock
        x, y = a[name], b[name]
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
        else:
            assert np.array_equal(x, y), name


def _physics(recording: Recording) -> dict[str, object]:
    """What an analysis says about the motion (not about the bus or the wall clock)."""
    result = analyze(recording)
    return {
        "tracking": result.tracking,
        "reversals": result.reversals,
        "zero_velocity": result.zero_velocity,
        "cycles": result.integrity.cycles,
    }


@pytest.mark.parametrize("trial", TRIALS)
def test_direct_equals_lockstep_bit_for_bit(trial: str, tmp_path: Path) -> None:
    spec = load_trial(trial).with_overrides(duration=DURATION, seed=3)
    lockstep = run_trial(spec, output=tmp_path / "lockstep.mcap")
    assert lockstep.lost_feedback == 0 and lockstep.aborted == ""
    direct = run_direct(prepare_trial(spec, output=tmp_path / "direct.mcap"), record=True)
    assert direct.result.cycles == lockstep.cycles == lockstep.planned_cycles
    on_bus = read_recording(tmp_path / "lockstep.mcap")
    from_file = read_recording(tmp_path / "direct.mcap")
    for recording in (direct.recording, from_file):
        _assert_tables_equal(on_bus.cycles, recording.cycles)
        _assert_tables_equal(on_bus.truth, recording.truth)
        assert _physics(recording) == _physics(on_bus)
    assert len(from_file.frames) == 0 and len(on_bus.frames) > 3 * lockstep.cycles
    assert from_file.metadata["trial"]["engine"] == "direct"
    assert on_bus.metadata["trial"]["engine"] == "bus"


XY_TRIAL = """name = "xy-x-pid"
description = "the X axis of the two-axis stage; Y idles (enabled by no one)"
plant = "xy-stage"
axis = "x"
seed = 5
pdo = "standard"
[reference]
kind = "sine"
amplitude = 0.01
peak_velocity = 0.0166667
cycles = 1
[controller]
kind = "pid"
kp = 3.9e7
ki = 2.0e8
kd = 4.3e5
derivative_filter_hz = 400.0
[feedforward]
mass = 2467.0
"""


def test_a_two_axis_plant_both_drives_truth_bit_for_bit(tmp_path: Path) -> None:
    """The xy-stage preset is two drives (nodes 1 and 2); the trial commands node 1, node 2
    gets every SYNC and no command (its own default cycle period 0x1006 = 1 ms): the direct
    engine steps and records both as the drive process does."""
    path = tmp_path / "xy.toml"
    path.write_text(XY_TRIAL, encoding="utf-8")
    spec = load_trial(str(path)).with_overrides(duration=0.2)
    lockstep = run_trial(spec, output=tmp_path / "lockstep.mcap")
    assert lockstep.lost_feedback == 0 and lockstep.aborted == ""
    direct = run_direct(prepare_trial(spec, output=tmp_path / "direct.mcap"), truth=True)
    on_bus = read_recording(tmp_path / "lockstep.mcap")
    _assert_tables_equal(on_bus.cycles, direct.recording.cycles)
    _assert_tables_equal(on_bus.truth, direct.recording.truth)
    nodes = direct.recording.truth["node_id"]
    assert sorted(set(nodes.tolist())) == [1, 2] and len(nodes) == 2 * 400
    idle = direct.recording.truth["t"][nodes == 2]
    assert idle[-1] == pytest.approx(400 * 1e-3)  # its own 1 ms period


def test_a_position_limit_fault_aborts_both_engines_at_the_same_cycle(tmp_path: Path) -> None:
    """The reversal heads for -0.2 m; limits of [-0.01, 0.05] m fault the drive (EMCY 0x8612,
    reference limit) in the same cycle on either engine. The direct master sees the fault in
    that cycle; over CAN with the compact plan the statusword travels in an event-driven TPDO
    sent after the cycle's feedback, which the master takes in that cycle or the next,
    as the two processes happen to be scheduled: the run ends there. Either engine then cycles
    the drive through its fault reaction (it brakes on its own, whatever the master sends) to
    FAULT: the same plant truth, bit for bit, braking included (before, the direct engine
    disabled the drive at once, its axis coasting unrecorded)."""
    spec = load_trial("hapticmaster-pd-none").with_overrides(
        position_limits=(-0.01, 0.05), duration=3.0
    )
    lockstep = run_trial(spec, output=tmp_path / "lockstep.mcap")
    direct = run_direct(prepare_trial(spec, output=tmp_path / "direct.mcap"), truth=True)
    assert "EMCY 0x8612" in lockstep.aborted and "EMCY 0x8612" in direct.result.aborted
    cycles = direct.result.cycles
    assert 1000 < cycles <= lockstep.cycles <= cycles + 1 < lockstep.planned_cycles
    on_bus = read_recording(tmp_path / "lockstep.mcap")
    faulted = on_bus.truth["cycle"] == cycles  # the cycle the drive faulted in, on either engine
    # it faulted on its braking distance, before the limit, and its reaction runs to FAULT
    assert on_bus.truth["motor_position"][faulted][0] > -0.01
    states = [e.message for e in direct.recording.log if "CiA 402 state" in e.message]
    assert "-> FAULT_REACTION_ACTIVE" in states[-2] and "-> FAULT (" in states[-1]
    for name in ("position", "error", "u_sent"):
        np.testing.assert_array_equal(on_bus.cycles[name][:cycles], direct.recording.cycles[name])
    braked = direct.recording.truth
    assert len(braked) > cycles + 20  # the reaction's cycles, recorded
    common = min(len(braked), len(on_bus.truth))
    assert len(on_bus.truth) - 2 <= common
    for name in ("motor_position", "load_velocity", "applied_force"):
        np.testing.assert_array_equal(on_bus.truth[name][:common], braked[name][:common])


def test_two_drives_faulting_in_one_cycle_both_have_their_emcy_on_the_log(
    tmp_path: Path, direct_drives: list[DirectDrive]
) -> None:
    """001's circle from 45 deg: X runs towards -, Y towards +. 1.2 s in (at feed), each drive's
    software position limit 0x607D on the side it runs to is written (as an SDO would) 50 counts
    behind where it is: both are beyond a limit, running outwards, and fault (EMCY 0x8612) in
    the next cycle. The log has both EMCY, as a bus carries both frames.
    Before, the direct engine logged the first drive's only."""

    def progress(done: int, cycles: int) -> None:
        if done >= 2400 and not fenced:
            x, y = direct_drives
            x.write(0x607D, 1, x.value(0x6064) + 50)  # X's min limit above it
            y.write(0x607D, 2, y.value(0x6064) - 50)  # Y's max limit below it
            fenced.append(done)

    fenced: list[int] = []
    spec = load_trial("xy-circle-2mmps-none").with_overrides(duration=1.5)
    run = run_direct(prepare_trial(spec, output=tmp_path / "xy.mcap"), progress=progress)
    assert fenced and run.result.cycles == fenced[0]  # the cycle after the writes
    assert [drive.fault_code for drive in direct_drives] == [0x8612, 0x8612]
    emcy = [(e.name, e.time_ns) for e in run.recording.log if e.message.startswith("EMCY 0x8612")]
    assert sorted(name for name, _ in emcy) == ["node 1", "node 2"]
    assert emcy[0][1] == emcy[1][1]  # the same cycle


def test_the_direct_engine_refuses_what_it_cannot_run(tmp_path: Path) -> None:
    spec = load_trial("hapticmaster-pd-gms")
    realtime = prepare_trial(spec.with_overrides(mode=Mode.REALTIME), output=tmp_path / "r.mcap")
    with pytest.raises(ConfigError, match=r"mode.*lockstep"):
        run_direct(realtime)
    code = CliRunner().invoke(cli, ["run", "--engine", "direct", "--mode", "realtime"])
    assert code.exit_code == 2 and "--engine" in code.output


def test_hil_run_engine_direct_records_cycles_and_truth_and_no_frames(tmp_path: Path) -> None:
    out = tmp_path / "d.mcap"
    args = ["run", "hapticmaster-pd-gms", "--engine", "direct", "--duration", "0.4"]
    result = CliRunner().invoke(cli, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "engine              direct" in result.output
    rec = read_recording(out)
    assert len(rec.cycles) == len(rec.truth) == 1000 and len(rec.frames) == 0
    assert not rec.truncated and rec.metadata["run"]["cycles"] == "1000"
    again = CliRunner().invoke(cli, [*args, "--out", str(out)])
    assert again.exit_code != 0 and "exists" in again.output  # never overwritten
