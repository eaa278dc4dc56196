"""`hil sweep` end to end on a local Dask cluster: the rows in the order of the axes, each equal
to the same point run on its own, a failed point in its row, a re-run that skips what is done,
Ctrl-C that keeps what finished, and the lockstep engine on the cluster too."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from hil.cli.main import cli
from hil.sweep.points import sweep_points
from hil.sweep.results import read_results
from hil.sweep.spec import load_sweep
from hil.sweep.trials import point_trial
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial

GRID = """name = "{name}"
base = "hapticmaster-pd-gms"
seed = 4

[grid]
duration = [{duration}]
"plant.friction.coulomb_scale" = [1.0, 1.5]        # 1.5 lifts Coulomb above static: refused
"compensator.gms.attraction" = [3.0e3, 1.0e4, 3.0e4]
"""


def _sweep_file(tmp_path: Path, name: str = "two-by-three", duration: float = 0.2) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(GRID.format(name=name, duration=duration), encoding="utf-8")
    return path


def test_a_2x3_sweep_on_two_workers_gives_every_row_in_order_and_resumes(tmp_path: Path) -> None:
    sweep_file, out = _sweep_file(tmp_path), tmp_path / "results.parquet"
    args = ["sweep", str(sweep_file), "--workers", "2", "--out", str(out)]
    first = CliRunner().invoke(cli, args)
    assert first.exit_code == 1, first.output  # three points fail, and say why
    assert "6 points, 0 already in" in first.output and "2 workers" in first.output
    assert "dashboard: http://" in first.output and "3 of 6 points failed" in first.output
    sweep = load_sweep(str(sweep_file))
    rows = read_results(out, sweep)
    assert [r["point"] for r in rows] == list(range(6))
    assert [(r["plant.friction.coulomb_scale"], r["compensator.gms.attraction"]) for r in rows] == [
        (scale, c) for scale in (1.0, 1.5) for c in (3.0e3, 1.0e4, 3.0e4)
    ]
    assert [r["status"] for r in rows] == ["ok"] * 3 + ["error"] * 3
    for row in rows[3:]:
        assert "plant_overrides.friction.coulomb_scale" in row["error"], row["error"]
        assert row["tracking.peak_position_error_m"] is None
    # each ok row is what the same point gives when run on its own
    points = sweep_points(sweep)
    for row in rows[:3]:
        spec = point_trial(sweep, points[row["point"]])
        alone = run_direct(prepare_trial(spec, output=tmp_path / "alone.mcap"))
        peak = alone.recording.cycles["error"]
        assert row["tracking.peak_position_error_m"] == float(abs(peak).max())
        assert row["integrity.cycles"] == 500 and row["engine"] == "direct"
    # a second run skips the done points and retries the failed ones
    again = CliRunner().invoke(cli, args)
    assert "6 points, 3 already in" in again.output and "3 to run" in again.output
    rerun = read_results(out, sweep)
    assert [r["wall_time_s"] for r in rerun[:3]] == [r["wall_time_s"] for r in rows[:3]]
    assert [r["status"] for r in rerun] == ["ok"] * 3 + ["error"] * 3
    # the failing value taken out of the sweep: the sweep file changed, so its points run
    # again (another fingerprint), and the rows of the points no longer in it count for
    # nothing (they stay in the file)
    text = sweep_file.read_text(encoding="utf-8").replace("[1.0, 1.5]", "[1.0]")
    sweep_file.write_text(text, encoding="utf-8")
    fewer = CliRunner().invoke(cli, args)
    assert fewer.exit_code == 0, fewer.output
    assert "3 points, 0 already in" in fewer.output and "(3 ok, 0 failed)" in fewer.output
    assert len(read_results(out, load_sweep(str(sweep_file)))) == 6
    again = CliRunner().invoke(cli, args)
    assert again.exit_code == 0 and "3 points, 3 already in" in again.output, again.output


def test_a_results_file_of_another_sweep_is_refused_and_kept(tmp_path: Path) -> None:
    out = tmp_path / "results.csv"
    out.write_text("point,other\n0,1\n", encoding="utf-8")
    result = CliRunner().invoke(cli, ["sweep", str(_sweep_file(tmp_path)), "--out", str(out)])
    assert result.exit_code == 1 and "--out" in result.output
    assert out.read_text(encoding="utf-8") == "point,other\n0,1\n"


def test_a_bad_scheduler_address_is_one_line(tmp_path: Path) -> None:
    args = ["sweep", str(_sweep_file(tmp_path)), "--out", str(tmp_path / "r.csv")]
    result = CliRunner().invoke(cli, [*args, "--scheduler", "nonsense"])
    assert result.exit_code == 1 and "--scheduler" in result.output, result.output
    assert "Traceback" not in result.output and len(result.output.strip().splitlines()) == 2
    assert not (tmp_path / "r.csv").exists()


def test_a_misspelt_sweep_key_fails_before_anything_runs(tmp_path: Path) -> None:
    path = tmp_path / "typo.toml"
    path.write_text(GRID.format(name="typo", duration=0.2).replace("attraction", "atraction"))
    result = CliRunner().invoke(cli, ["sweep", str(path), "--out", str(tmp_path / "r.csv")])
    assert result.exit_code == 1 and "atraction" in result.output
    assert "dashboard" not in result.output and not (tmp_path / "r.csv").exists()


def test_the_lockstep_engine_runs_points_on_the_cluster_too(tmp_path: Path) -> None:
    """One worker, the two points of coulomb scale 1.0 and 1.1 over CAN: each its own emulated
    drive process; recorded, and the recording equal to the row."""
    path = tmp_path / "lockstep.toml"
    path.write_text(
        'name = "lockstep"\nbase = "hapticmaster-pd-gms"\n[grid]\nduration = [0.2]\n'
        '"plant.friction.coulomb_scale" = [1.0, 1.1]\n',
        encoding="utf-8",
    )
    out, record = tmp_path / "r.parquet", tmp_path / "rec"
    args = ["sweep", str(path), "--engine", "lockstep", "--workers", "1", "--out", str(out)]
    result = CliRunner().invoke(cli, [*args, "--record", str(record)])
    assert result.exit_code == 0, result.output
    rows = read_results(out, load_sweep(str(path)))
    assert [r["status"] for r in rows] == ["ok", "ok"] and rows[0]["engine"] == "lockstep"
    assert rows[0]["timing.sync_frames"] == 500  # a SYNC per cycle: it went over the bus
    from hil.recording import read_recording

    for row in rows:
        rec = read_recording(Path(row["recording.file"]))
        assert rec.metadata["trial"]["engine"] == "bus"
        assert float(abs(rec.cycles["error"]).max()) == row["tracking.peak_position_error_m"]
    truths = [read_recording(Path(r["recording.file"])).truth["friction_force"] for r in rows]
    assert abs(truths[1]).max() > abs(truths[0]).max()  # the plant of 1.1 rubs harder


@pytest.mark.skipif(not hasattr(signal, "SIGINT"), reason="needs POSIX signals")
def test_ctrl_c_stops_the_sweep_keeps_what_finished_and_a_rerun_completes(
    tmp_path: Path,
) -> None:
    sweep_file = tmp_path / "long.toml"
    sweep_file.write_text(
        'name = "long"\nbase = "hapticmaster-pd-gms"\nseed = {range = [1, 8]}\n'
        "[grid]\nduration = [1.5]\n",
        encoding="utf-8",
    )
    out = tmp_path / "r.csv"
    cmd = [sys.executable, "-m", "hil", "sweep", str(sweep_file), "--workers", "1"]
    proc = subprocess.Popen(  # a session of its own: Ctrl-C as a terminal sends it
        [*cmd, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True,
    )  # fmt: skip
    assert proc.stdout is not None
    deadline = time.monotonic() + 120.0
    while True:  # a progress line with points done and points still to run
        line = proc.stdout.readline()
        assert time.monotonic() < deadline and proc.poll() is None, line
        done_so_far = re.match(r"long: (\d+)/8 points", line)
        if done_so_far and 1 <= int(done_so_far.group(1)) < 7:
            break
    os.killpg(proc.pid, signal.SIGINT)  # to the whole group, the workers included
    output, _ = proc.communicate(timeout=60.0)
    assert proc.returncode == 130, output
    assert "stopped: run the same command again" in output
    rows = read_results(out, load_sweep(str(sweep_file)))
    done = [r for r in rows if r["status"] == "ok"]
    assert 1 <= len(done) < 8, output
    stopped = [r for r in rows if r["status"] == "error"]
    assert all(
        r["error"].startswith("STOPPED by the operator (sweep stopped) after ") for r in stopped
    ), stopped
    assert all(r["outcome.kind"] == "stopped" for r in stopped), stopped
    again = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"{len(done)} already in" in again.stdout
    assert [r["status"] for r in read_results(out, load_sweep(str(sweep_file)))] == ["ok"] * 8
