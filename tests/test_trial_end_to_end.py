"""`hil run` end to end: the controller in this process, the emulated drive as a child process,
one MCAP file read back with the mcap reader; `hil analyze --json` against a direct
computation; the 002 physics; stops by SIGINT and SIGKILL; bad input."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hil.bus.load import frame_bits
from hil.cli.main import cli
from hil.recording import read_recording
from hil.recording.run_summary import recorded_real_time_factor
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.runner import run_trial
from hil.trial.spec import DobSpec, load_trial, parse_trial
from tests.conftest import child_processes, process_state

RATE = 2500.0


def _run(args: list[str]) -> tuple[int, str]:
    result = CliRunner().invoke(cli, args)
    return result.exit_code, result.output


def test_hil_run_records_every_frame_cycle_and_truth_and_analyze_agrees(tmp_path: Path) -> None:
    out = tmp_path / "short.mcap"
    spec = load_trial("hapticmaster-pd-gms").with_overrides(duration=1.0)
    result = run_trial(spec, output=out)
    assert result.cycles == result.planned_cycles == 2500
    assert result.lost_feedback == 0
    rec = read_recording(out)
    assert not rec.truncated and rec.problem == ""
    # every CAN frame the controller side sent and received, with its direction
    directions = rec.frames["direction"]
    assert int(np.sum(directions == "tx")) == result.frames_sent
    assert int(np.sum(directions == "rx")) == result.frames_received
    ids, cycle_of = rec.frames["id"], rec.frames["cycle"]
    # each cycle put exactly its SYNC and RPDO1 (compact: target torque) on the bus and got
    # exactly its TPDO1 back, tagged with the cycle
    for can_id, direction in ((0x080, "tx"), (0x201, "tx"), (0x181, "rx")):
        in_cycles = (ids == can_id) & (directions == direction) & (cycle_of >= 0)
        assert sorted(cycle_of[in_cycles]) == list(range(2500)), hex(can_id)
    # after the cycles: zero torque twice (stop, then disable), no more SYNC
    assert int(np.sum((ids == 0x080) & (cycle_of < 0))) == 0
    assert int(np.sum((ids == 0x201) & (cycle_of < 0))) == 2
    # the controlword shutdown by SDO on the way out: 0x6040 := 0x0006
    sdo = [bytes(d) for d, i in zip(rec.frames["data"], ids, strict=True) if i == 0x601]
    assert bytes.fromhex("2b 40 60 00 06 00 00 00") == sdo[-1]
    # one controller record and one truth record per cycle (the drive steps once per SYNC)
    assert list(rec.cycles["cycle"]) == list(range(2500))
    assert len(rec.truth) == result.truth_records == 2500
    assert list(rec.truth["cycle"]) == list(range(2500))
    # truth and feedback agree: the encoder reading is the true motor position, quantized
    count = 0.0102 / 2000
    np.testing.assert_array_less(
        np.abs(rec.truth["motor_position"] - rec.cycles["position"]), 3 * count
    )
    # metadata: the trial, the plant, the software, the host, and the trial file attached
    assert {"trial", "plant", "software", "host", "recorder"} <= set(rec.metadata)
    assert rec.metadata["trial"]["name"] == "hapticmaster-pd-gms"
    assert rec.metadata["trial"]["seed"] == "1"
    assert "hapticmaster-z" in rec.metadata["plant"]["preset_toml"]
    assert rec.attachments[0].data.decode() == spec.text
    # what the run came to, written as the recording closed (hil reproduce reads its speed)
    run = rec.metadata["run"]
    assert (run["cycles"], run["planned_cycles"], run["aborted"]) == ("2500", "2500", "")
    assert float(run["wall_time_s"]) == result.wall_time
    assert recorded_real_time_factor(rec.metadata) == result.real_time_factor
    assert result.real_time_factor == pytest.approx(1.0 / result.wall_time)  # 1 s simulated
    # the controller's terms add up, what was sent is the total within the drive's force
    # limit (its max torque 0x6072 at the nut), and the drive was commanded that
    cycles = rec.cycles
    total = cycles["u_inertia"] + cycles["u_friction"] + cycles["u_feedback"] + cycles["u_extra"]
    np.testing.assert_allclose(total, cycles["u_total"], atol=1e-9)
    limit = 0.068 * 20.0 * 2 * math.pi / 0.0102  # [N] Kt x 20 A through the 10.2 mm lead
    within = np.abs(cycles["u_total"]) < 0.999 * limit
    assert np.array_equal(cycles["u_sent"][within], cycles["u_total"][within])
    assert np.all(np.abs(cycles["u_sent"]) <= limit * (1 + 1e-9))
    step = 0.136 / 1000  # [N m] one per mille of the rated torque: what the RPDO resolves
    commanded = cycles["u_sent"][:-1] * 0.0102 / (2 * math.pi)
    np.testing.assert_allclose(
        rec.truth["commanded_torque"][1:], np.round(commanded / step) * step, atol=1e-12
    )
    # hil analyze --json equals a direct computation from the records
    code, output = _run(["analyze", str(out), "--json"])
    assert code == 0
    report = json.loads(output)
    error = cycles["ref_position"] - cycles["position"]
    assert report["peak_position_error_m"] == pytest.approx(np.max(np.abs(error)), rel=1e-12)
    assert report["rms_position_error_m"] == pytest.approx(np.sqrt(np.mean(error**2)), rel=1e-12)
    verror = cycles["ref_velocity"] - cycles["velocity"]
    assert report["peak_velocity_error_m_per_s"] == pytest.approx(np.max(np.abs(verror)), rel=1e-12)
    assert report["cycles"] == 2500
    assert report["truncated"] is False
    # bus load of the compact mapping at 2500 Hz: SYNC, a 2-byte RPDO and an 8-byte TPDO
    bits = frame_bits(0) + frame_bits(2) + frame_bits(8)
    assert bits == 55 + 75 + 135
    assert report["bus_load_worst"] == pytest.approx(bits * RATE / 1_000_000)


def _peak_error_um(trial: str, tmp_path: Path) -> float:
    """The peak position error [µm] over the first 3.5 s: the reversal at 3 s and the
    approach to it (the Table 7.1 matrix test runs all four reversals)."""
    out = tmp_path / f"{trial}.mcap"
    spec = load_trial(trial).with_overrides(duration=3.5)
    cycles = run_direct(prepare_trial(spec, output=out)).recording.cycles
    return float(np.max(np.abs(cycles["ref_position"] - cycles["position"]))) * 1e6


def test_pd_on_the_002_reversal_matches_the_document_and_gms_cuts_it_4x(tmp_path: Path) -> None:
    """002 Table 7.1: PD without compensation 140 um peak; with GMS feedforward 18 um (on the
    direct engine, which equals lockstep bit for bit: tests/test_direct_engine.py)."""
    none = _peak_error_um("hapticmaster-pd-none", tmp_path)
    gms = _peak_error_um("hapticmaster-pd-gms", tmp_path)
    assert 140 / 2 < none < 140 * 2
    assert gms < none / 4


def _start_run(out: Path, *extra: str) -> subprocess.Popen[str]:
    args = [sys.executable, "-m", "hil", "run", "hapticmaster-pd-none", "--out", str(out), *extra]
    return subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )  # fmt: skip


def _wait_for_cycles(out: Path, proc: subprocess.Popen[str], min_bytes: int = 200_000) -> None:
    deadline = time.monotonic() + 60
    while not (out.exists() and out.stat().st_size > min_bytes):
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        assert time.monotonic() < deadline
        time.sleep(0.05)


def test_sigkill_mid_trial_leaves_a_file_that_analyze_reads_and_reports_cut_off(
    tmp_path: Path,
) -> None:
    out = tmp_path / "killed.mcap"
    proc = _start_run(out)
    _wait_for_cycles(out, proc)
    drives = sorted(child_processes(proc.pid))
    assert len(drives) == 1
    proc.kill()
    proc.communicate(timeout=30)
    # the emulated drive stops with its runner (PR_SET_PDEATHSIG), it is not left behind
    deadline = time.monotonic() + 10
    while os.path.exists(f"/proc/{drives[0]}") and time.monotonic() < deadline:
        time.sleep(0.05)
        with contextlib.suppress(ChildProcessError):
            os.waitpid(drives[0], os.WNOHANG)
    state = process_state(drives[0])
    assert state is None or state[0] == "Z"
    code, output = _run(["analyze", str(out), "--json"])
    assert code == 0
    report = json.loads(output)
    assert report["truncated"] is True
    assert report["cycles"] > 100
    assert report["outcome"] == "unfinished"  # no run record: never called complete
    code, text = _run(["analyze", str(out)])
    assert code == 0 and "truncated" in text.lower()
    assert "outcome             UNFINISHED: no run record" in text and "complete" not in text


def test_bad_input_gives_one_line_errors_and_never_overwrites(tmp_path: Path) -> None:
    existing = tmp_path / "keep.mcap"
    existing.write_bytes(b"precious")
    code, output = _run(["run", "--out", str(existing), "--duration", "0.1"])
    assert code != 0 and "exists" in output and "--force" in output
    assert existing.read_bytes() == b"precious"

    code, output = _run(["run", "no-such-trial"])
    assert code != 0 and "unknown trial" in output and len(output.strip().splitlines()) == 1

    code, output = _run(["run", "--plant", "no-such-plant", "--out", str(tmp_path / "a.mcap")])
    assert code == 2 and "'--plant': 'no-such-plant' is not a plant preset" in output
    assert len(output.strip().splitlines()) == 1

    code, output = _run(["run", "--compensator", "magic", "--out", str(tmp_path / "b.mcap")])
    assert code == 2 and "'--compensator': 'magic' is not one of 'none', 'static'" in output
    assert len(output.strip().splitlines()) == 1

    code, output = _run(["run", "--dob", "2000", "--out", str(tmp_path / "c.mcap")])
    assert code != 0 and "'dob.bandwidth'" in output and "Nyquist" in output
    assert len(output.strip().splitlines()) == 1 and not (tmp_path / "c.mcap").exists()

    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\nplant = [\n")
    code, output = _run(["run", str(bad)])
    assert code != 0 and "bad.toml" in output and "not valid TOML" in output
    assert len(output.strip().splitlines()) == 1

    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello")
    code, output = _run(["analyze", str(not_mcap)])
    assert code != 0 and "notes.mcap" in output and len(output.strip().splitlines()) == 1

    code, output = _run(["analyze", str(tmp_path / "missing.mcap")])
    assert code != 0 and "missing.mcap" in output

    unreadable = tmp_path / "locked.mcap"
    unreadable.mkdir()
    code, output = _run(["analyze", str(unreadable)])
    assert code != 0 and "locked.mcap" in output
    assert not list(tmp_path.glob("a.mcap")) and not list(tmp_path.glob("b.mcap"))


def test_a_trial_whose_emulated_drive_dies_aborts_with_a_message_and_keeps_the_file(
    tmp_path: Path,
) -> None:
    out = tmp_path / "drive-died.mcap"
    proc = _start_run(out)
    _wait_for_cycles(out, proc)
    drives = sorted(child_processes(proc.pid))
    assert len(drives) == 1
    os.kill(drives[0], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1
    last = stderr.strip().splitlines()[-1]
    # the controller side's supervision notices first (stale feedback), then the drive's exit
    assert last.startswith(
        "Error: trial aborted: supervision: node 1: no fresh feedback for 6 cycles in a row "
        "(limits.stale_cycles 5) at cycle "
    )
    assert "emulated drive exited with status -9" in last
    rec = read_recording(out)
    assert not rec.truncated and len(rec.cycles) > 100
    run = rec.metadata["run"]
    assert (
        run["outcome"] == "aborted"
        and run["outcome_reason"] == last[len("Error: trial aborted: ") :]
    )
    assert (
        # the cycles that ran, then the one that tripped (recorded with its feedback)
        f"\noutcome             ABORTED after {len(rec.cycles) - 1} of 30000 cycles: supervision: "
        "node 1: no fresh feedback" in stdout
    )


def test_the_drive_faults_beyond_the_trials_position_limits_and_the_trial_aborts(
    tmp_path: Path,
) -> None:
    """The reversal goes down to -0.2 m; limits of [-0.01, 0.05] m stop it at -1 cm: the drive
    faults when its braking distance reaches the limit, before it (and brakes to rest there)."""
    spec = load_trial("hapticmaster-pd-none").with_overrides(
        position_limits=(-0.01, 0.05), duration=3.0
    )
    result = run_trial(spec, output=tmp_path / "limits.mcap")
    assert "EMCY 0x8612" in result.aborted  # reference limit
    rec = read_recording(tmp_path / "limits.mcap")
    assert -0.0100 < float(np.min(rec.cycles["position"])) < -0.009
    # the master cycles on while the drive's fault reaction brakes (the SYNC drives its
    # cycle), so that it ends in FAULT at rest inside the limit, not cut short by the disable
    states = [e.message for e in rec.log if e.name == "node 1"]
    assert any("FAULT_REACTION_ACTIVE -> FAULT " in s for s in states), states
    assert len(rec.truth) > result.cycles + 10
    assert float(np.min(rec.truth["motor_position"])) > -0.0100  # the limit's encoder side


def test_the_disturbance_observer_estimates_the_true_friction(tmp_path: Path) -> None:
    """000's DOB at 20 Hz on the HapticMaster sliding at -0.1 m/s: its estimate (u_extra) is
    the ground-truth friction force of the emulated drive."""
    spec = replace(
        load_trial("hapticmaster-pd-none").with_overrides(duration=2.0), dob=DobSpec(20.0)
    )
    result = run_trial(spec, output=tmp_path / "dob.mcap")
    assert result.aborted == "" and result.cycles == 5000
    rec = read_recording(tmp_path / "dob.mcap")
    sliding = rec.cycles["t"] > 1.0  # constant -0.1 m/s from 1 s on
    estimate = float(np.mean(rec.cycles["u_extra"][sliding]))
    truth = float(np.mean(rec.truth["friction_force"][sliding]))
    assert truth == pytest.approx(-(32.3 + 140.0 * 0.1), rel=0.05)  # 002 Table 5.1, - side
    assert estimate == pytest.approx(truth, rel=0.02)
    resolved = json.loads(rec.metadata["trial"]["resolved"])
    assert resolved["dob"]["bandwidth"] == 20.0


def test_a_dob_table_in_a_trial_file_is_read_strictly() -> None:
    base = {
        "name": "x", "plant": "hapticmaster-z", "reference": {"kind": "reversal"},
        "controller": {"kind": "hapticmaster-pd", "k": 3.16e5},
    }  # fmt: skip
    spec = parse_trial({**base, "dob": {"bandwidth": 30.0, "mass": 20.0}}, "t.toml")
    assert spec.dob == DobSpec(30.0, 20.0, 0.0, None)  # the bound: the plant's peak force
    with pytest.raises(Exception, match=r"t.toml: 'dob.gain': unknown key"):
        parse_trial({**base, "dob": {"bandwidth": 30.0, "gain": 2.0}}, "t.toml")
    with pytest.raises(Exception, match=r"'dob.bandwidth'"):
        parse_trial({**base, "dob": {"bandwidth": -1.0}}, "t.toml")


def test_every_shipped_trial_prepares_and_an_override_takes_the_plants_parameters(
    tmp_path: Path,
) -> None:
    from friction import GMSFriction, LuGreFriction, StaticFriction
    from friction.arctan import OneSidedArctanFriction
    from hil.compensation import ClassicCompensator, ModelFeedforward, SincCompensator
    from hil.compensation.base import CompensatorSum
    from hil.trial.prepare import prepare_trial
    from hil.trial.spec import trial_names

    expected = {"none": type(None), "classic": ClassicCompensator, "gms": GMSFriction,
                "lugre": LuGreFriction, "one-sided-arctan": OneSidedArctanFriction,
                "sinc": SincCompensator, "static": StaticFriction,
                "static+gms": CompensatorSum}  # fmt: skip
    for name in trial_names():
        spec = load_trial(name)
        law = prepare_trial(spec, output=tmp_path / f"{name}.mcap").law
        comp = law.compensator
        model = comp.model if isinstance(comp, ModelFeedforward) else comp
        assert isinstance(model, expected[spec.compensator_kind]), name
        assert law.use_velocity_error  # the derivative from the measured velocity (002: tacho)
    spec = load_trial("hapticmaster-pd-none").with_overrides(compensator_kind="lugre")
    comp = prepare_trial(spec, output=tmp_path / "o.mcap").law.compensator
    assert isinstance(comp, ModelFeedforward) and isinstance(comp.model, LuGreFriction)
    assert comp.model.sigma0 == 1.3e6  # 002 section 6.3, from hil/compensation/presets
    # the recording's resolved trial holds the parameters it ran with
    prepared = prepare_trial(load_trial("hapticmaster-pd-gms"), output=tmp_path / "g.mcap")
    assert prepared.spec.compensator["gms"]["attraction"] == 1.0e4


def test_the_sinc_compensator_removes_most_of_the_ball_screws_reversal_error(
    tmp_path: Path,
) -> None:
    """000 on its own plant: a 10 mm sine at 1 m/min; the sinc compensator takes the error at
    the velocity reversal down by far more than half (000: 4.2 -> 0.92 um with its PTC + DOB
    loop; this bench's assumed PID gives larger errors, the ratio is the point). On the direct
    engine, which equals lockstep bit for bit (tests/test_direct_engine.py)."""
    errors = {}
    for kind in ("none", "sinc"):
        spec = load_trial(f"ballscrew-x-pid-{kind}")
        run = run_direct(prepare_trial(spec, output=tmp_path / f"{kind}.mcap"))
        result = run.result
        assert result.aborted == "" and result.cycles == result.planned_cycles
        t, error = run.recording.cycles["t"], run.recording.cycles["error"]
        near = np.abs(t - math.pi / (0.0166667 / 0.01)) < 0.1  # the reversal at t = pi / w
        errors[kind] = float(np.max(np.abs(error[near])))
    assert errors["none"] > 30e-6  # the rolling friction's 2 A0 swing against the PID
    assert errors["sinc"] < errors["none"] / 5
