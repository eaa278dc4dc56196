"""How a trial ended, honestly: the outcome in the recording's run record (read back with the
mcap reader), on /log, in ``hil analyze`` (text and JSON), ``hil compare``, a sweep's row, and
the exit status of ``hil run`` (0 completed, 130 SIGINT, 143 SIGTERM, 1 abort or fault). The
signals go to the real CLI process (``python -m hil run``, its own bus port), in the start-up
and in the cycles, twice each; the physics of the fault runs on the direct engine."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import click
import pytest
from click.testing import CliRunner
from mcap.reader import make_reader

from hil.cli.main import _LazyGroup, cli
from hil.cli.signals import interruptible
from hil.identify.errors import IdentificationError
from hil.identify.experiments import run_trial_recorded
from hil.recording import Recording, read_recording
from hil.recording.run_summary import OutcomeKind, RunOutcome, recorded_outcome, trial_outcome
from hil.sweep.point import PointTask, run_point
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.runner import run_trial
from hil.trial.spec import load_trial
from protocols.emcy_meaning import emcy_meaning

TRIAL = "hapticmaster-pd-none"
CONTROLWORD_SDO = bytes.fromhex("2b 40 60 00")  # expedited download of 2 bytes to 0x6040
LIMITS = "[-0.01, 0.05]"  # [m] the reversal goes down to -0.2 m: it crosses -1 cm in 0.4 s


def _run_metadata(path: Path) -> dict[str, str]:
    """The ``run`` metadata record, read with the mcap reader itself."""
    with path.open("rb") as f:
        records = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}
    return records["run"]


def _analyze(path: Path) -> tuple[str, dict[str, object]]:
    runner = CliRunner()
    text = runner.invoke(cli, ["analyze", str(path)])
    assert text.exit_code == 0, text.output
    data = runner.invoke(cli, ["analyze", str(path), "--json"])
    assert data.exit_code == 0, data.output
    return text.output, json.loads(data.output)


def _outcome_line(text: str) -> str:
    return next(line for line in text.splitlines() if line.startswith("outcome "))[20:]


def _start(out: Path, *extra: str) -> subprocess.Popen[str]:
    args = [sys.executable, "-m", "hil", "run", TRIAL, "--out", str(out), *extra]
    return subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )  # fmt: skip


def _assert_shut_down_last(rec: Recording) -> None:
    """The drive's last commands: zero torque (RPDO1), then the controlword shutdown 0x0006
    written by SDO and confirmed, after the enable 0x000F (the state change's event TPDO may
    come after the NMT pre-operational that follows, or not at all: CiA 301 sends no PDO
    then)."""
    data = [bytes(d) for d in rec.frames["data"]]
    frames = list(zip(rec.frames["id"].tolist(), data, strict=True))
    writes = [k for k, (i, d) in enumerate(frames) if i == 0x601 and d[:4] == CONTROLWORD_SDO]
    words = [int.from_bytes(frames[k][1][4:6], "little") for k in writes]
    assert 0x000F in words and words[-1] == 0x0006 and words.index(0x000F) < len(words) - 1
    last = writes[-1]
    assert (0x581, bytes.fromhex("60 40 60 00 00 00 00 00")) in frames[last + 1 :]
    torques = [d for i, d in frames[:last] if i == 0x201]
    assert torques and torques[-1] == b"\x00\x00"


def _wait_for(condition: object, proc: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + 60
    while not condition():  # type: ignore[operator]
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.005)


def _signal_twice(proc: subprocess.Popen[str], sig: int, gap: float) -> tuple[str, str]:
    """``sig`` to ``proc``, again ``gap`` [s] later; then its stdout and stderr once it ended."""
    proc.send_signal(sig)
    time.sleep(gap)
    proc.send_signal(sig)
    return proc.communicate(timeout=60)


def test_sigint_twice_in_the_start_up_stops_the_trial_before_a_cycle_and_exits_130(
    tmp_path: Path,
) -> None:
    """The recording is opened first: a signal from then on is taken (and the second one
    changes nothing): no cycle runs, the file is finished and says who stopped it."""
    out = tmp_path / "start-up.mcap"
    proc = _start(out, "--duration", "2")
    _wait_for(out.exists, proc)
    stdout, stderr = _signal_twice(proc, signal.SIGINT, 0.02)
    assert proc.returncode == 130, stderr
    run = _run_metadata(out)
    assert (run["outcome"], run["stopped_by"], run["cycles"]) == ("stopped", "SIGINT", "0")
    assert run["planned_cycles"] == "5000" and run["outcome_reason"] == ""
    assert stderr.strip().splitlines()[-1] == (
        "trial STOPPED by the operator (SIGINT) after 0 of 5000 cycles"
    )
    text, data = _analyze(out)
    assert _outcome_line(text) == "STOPPED by the operator (SIGINT) after 0 of 5000 cycles"
    assert "complete" not in text and "complete" not in stdout
    assert (data["outcome"], data["stopped_by"], data["cycles"]) == ("stopped", "SIGINT", 0)
    log = [e.message for e in read_recording(out).log]
    assert log[-1].startswith("trial ended: STOPPED by the operator (SIGINT) after 0 of 5000")


def test_sigterm_twice_in_the_cycles_disables_the_drive_and_exits_143(tmp_path: Path) -> None:
    out = tmp_path / "cycles.mcap"
    proc = _start(out, "--duration", "20")
    _wait_for(lambda: out.exists() and out.stat().st_size > 200_000, proc)  # in the cycles
    _, stderr = _signal_twice(proc, signal.SIGTERM, 0.01)
    assert proc.returncode == 143, stderr
    run = _run_metadata(out)
    assert (run["outcome"], run["stopped_by"]) == ("stopped", "SIGTERM")
    assert 0 < int(run["cycles"]) < int(run["planned_cycles"]) == 50_000
    rec = read_recording(out)
    assert not rec.truncated and len(rec.cycles) == int(run["cycles"])
    _assert_shut_down_last(rec)
    text, data = _analyze(out)
    assert _outcome_line(text) == (
        f"STOPPED by the operator (SIGTERM) after {len(rec.cycles)} of 50000 cycles"
    )
    assert data["outcome"] == "stopped" and data["planned_cycles"] == 50_000


class _StopAt:
    """A stop asked for at the n-th time the runner looks (its start-up's checkpoints, then
    each cycle)."""

    def __init__(self, n: int) -> None:
        self.n, self.looks, self.reason = n, 0, "test"

    def is_set(self) -> bool:
        self.looks += 1
        return self.looks >= self.n


def test_a_stop_after_the_enable_runs_no_cycle_and_leaves_the_drive_disabled(
    tmp_path: Path,
) -> None:
    """On the bus, the runner looks after opening the bus, before the drive's connection,
    configuration and enable, and after the enable: the fifth look stops it there."""
    spec = load_trial(TRIAL).with_overrides(duration=1.0)
    result = run_trial(spec, output=tmp_path / "enabled.mcap", stop=_StopAt(5))
    assert result.outcome == RunOutcome(OutcomeKind.STOPPED, "", "test", 0, 2500, None)
    rec = read_recording(tmp_path / "enabled.mcap")
    assert any(e.message.endswith("-> OPERATION_ENABLED (statusword 0x1237)") for e in rec.log)
    _assert_shut_down_last(rec)
    assert len(rec.cycles) == 0 and rec.metadata["run"]["outcome"] == "stopped"


def _limited_trial(tmp_path: Path) -> Path:
    text = (Path("hil/trial/presets") / f"{TRIAL}.toml").read_text()
    text = text.replace("position_limits = [-0.25, 0.05]", f"position_limits = {LIMITS}")
    path = tmp_path / "limited.toml"
    path.write_text(text)
    return path


def test_a_drive_fault_is_named_by_its_emcy_code_and_exits_1(tmp_path: Path) -> None:
    out = tmp_path / "fault.mcap"
    result = CliRunner().invoke(
        cli, ["run", str(_limited_trial(tmp_path)), "--engine", "direct", "--duration", "1",
              "--out", str(out)],
    )  # fmt: skip
    assert result.exit_code == 1
    run = _run_metadata(out)
    assert (run["outcome"], run["emcy_code"]) == ("fault", "0x8612")
    assert run["emcy_meaning"].startswith("position limit")
    assert run["outcome_reason"].startswith("node 1: drive faulted (statusword 0x")
    cycles = int(run["cycles"])
    assert 0 < cycles < 2500
    headline = f"DRIVE FAULT after {cycles} of 2500 cycles: EMCY 0x8612 position limit"
    last = result.output.strip().splitlines()[-1]
    assert last.startswith(f"Error: trial ended: {headline}")
    text, data = _analyze(out)
    assert _outcome_line(text).startswith(headline) and "complete" not in text
    assert (data["outcome"], data["fault_emcy_code"]) == ("fault", 0x8612)
    compared = CliRunner().invoke(cli, ["compare", str(out)])
    assert compared.output.splitlines()[1].split()[:2] == [TRIAL, "fault"]
    assert compared.output.splitlines()[-1].startswith(f"not completed, {TRIAL}: {headline}")


def test_a_sweep_row_of_a_faulted_trial_says_so(tmp_path: Path) -> None:
    spec = load_trial(str(_limited_trial(tmp_path))).with_overrides(duration=1.0)
    outcome = run_point(PointTask(0, "k", spec, "direct"))
    assert outcome.status == "error" and outcome.comparison is not None
    assert outcome.error.startswith("DRIVE FAULT after ") and "EMCY 0x8612" in outcome.error
    assert outcome.metrics["outcome"] == "fault" and outcome.comparison.outcome == "fault"


def test_only_a_completed_trial_exits_0_and_a_stop_before_the_start_is_no_completion(
    tmp_path: Path,
) -> None:
    out = tmp_path / "whole.mcap"
    result = CliRunner().invoke(
        cli, ["run", TRIAL, "--engine", "direct", "--duration", "0.2", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert _run_metadata(out)["outcome"] == "completed"
    assert "\noutcome             completed: 500 of 500 cycles\n" in result.output
    prepared = prepare_trial(load_trial(TRIAL).with_overrides(duration=0.2))
    stopped = run_direct(prepared, stop=_StopAt(1))
    assert stopped.result.outcome.kind is OutcomeKind.STOPPED and stopped.result.cycles == 0
    assert recorded_outcome(stopped.recording.metadata) == stopped.result.outcome


def test_outcomes_read_from_any_run_record_never_call_a_partial_run_complete() -> None:
    assert recorded_outcome({}).kind is OutcomeKind.UNFINISHED  # the controller was killed
    # a record of a run without every cycle (or with none) that says completed is not believed
    for cycles in ("0", "10"):
        record = {"run": {"cycles": cycles, "planned_cycles": "100", "outcome": "completed"}}
        assert recorded_outcome(record).kind is OutcomeKind.ABORTED
    # a record from before outcomes: judged from its cycles and abort text
    fault = "node 1: drive faulted (statusword 0x0218, EMCY 0x8100)"
    old = {"run": {"cycles": "40", "planned_cycles": "100", "aborted": fault}}
    assert recorded_outcome(old) == RunOutcome(OutcomeKind.FAULT, fault, "", 40, 100, 0x8100)
    old = {"run": {"cycles": "40", "planned_cycles": "100", "aborted": ""}}
    assert recorded_outcome(old).kind is OutcomeKind.STOPPED
    assert trial_outcome(cycles=0, planned_cycles=0).kind is OutcomeKind.ABORTED
    assert trial_outcome(cycles=5, planned_cycles=5, problems=["x"]).kind is OutcomeKind.ABORTED


@pytest.mark.parametrize(
    ("code", "meaning"),
    [
        (0x8612, "position limit"),
        (0x8130, "heartbeat or life guard error"),
        (0x8250, "RPDO timeout"),
        (0x8150, "communication error"),  # a code of the family this bench does not name
        (0x2310, "current error"),
        (0xFF01, "device-specific error"),
    ],
)
def test_an_emcy_code_is_explained(code: int, meaning: str) -> None:
    assert emcy_meaning(code).startswith(meaning)


def test_a_dask_command_exits_with_the_first_signals_status_and_ignores_the_second() -> None:
    """sweep and reproduce: SIGTERM interrupts as Ctrl-C does; while the interrupted command
    finishes its points, a second signal is ignored; the status is SIGTERM's."""
    finished = []

    @interruptible
    def command() -> None:
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5.0)  # the handler interrupts the wait
        except KeyboardInterrupt:
            os.kill(os.getpid(), signal.SIGINT)  # ignored: the points in flight are kept
            finished.append(True)
            raise

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as stopped:
        command()
    assert stopped.value.code == 143 and finished == [True]
    assert signal.getsignal(signal.SIGTERM) is before


def test_ctrl_c_before_a_command_took_the_signal_over_exits_130() -> None:
    @click.group(cls=_LazyGroup)
    def group() -> None:
        pass

    @group.command("boom")
    def boom() -> None:
        raise KeyboardInterrupt

    assert CliRunner().invoke(group, ["boom"]).exit_code == 130


def test_identification_fits_only_a_completed_trial(tmp_path: Path) -> None:
    spec = load_trial(TRIAL).with_overrides(duration=0.2)
    with pytest.raises(IdentificationError, match=r"a completed run, got STOPPED .* after 0 of"):
        run_trial_recorded(spec, tmp_path / "id.mcap", engine="direct", stop=_StopAt(1))


class _BreaksAt(_StopAt):
    """A stop whose n-th look fails (an error of no bench kind in the runner's steps)."""

    def is_set(self) -> bool:
        if super().is_set():
            raise RuntimeError("the stop broke")
        return False


def test_an_unexpected_error_in_the_start_up_is_recorded_as_an_abort_not_a_killed_run(
    tmp_path: Path,
) -> None:
    """The third look comes after the drive's connection: the error reaches the caller, and
    the recording's run record says the trial aborted with it (without one, the file reads
    as the recording of a controller that was killed)."""
    out = tmp_path / "broken.mcap"
    with pytest.raises(RuntimeError, match="the stop broke"):
        run_trial(load_trial(TRIAL).with_overrides(duration=0.2), output=out, stop=_BreaksAt(3))
    run = _run_metadata(out)
    assert (run["outcome"], run["cycles"]) == ("aborted", "0")
    assert run["outcome_reason"] == "RuntimeError: the stop broke"
    assert recorded_outcome(read_recording(out).metadata).kind is OutcomeKind.ABORTED


@pytest.mark.parametrize("engine", ["bus", "direct"])
def test_an_error_part_way_keeps_the_cycles_that_ran_and_says_after_how_many(
    engine: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A controller that fails at cycle 40 (a defect, not a trip): the error reaches the
    caller, and the recording holds the 40 cycles before it with a run record that says so
    (aborted by the error after 40 cycles, not after 0), on both engines; the drive is left
    disabled."""
    from hil.trial.controller import AxesController

    control = AxesController.control

    def failing(self: AxesController, k: int, feedback: object) -> list[float]:
        if k == 40:
            raise RuntimeError("a defect in the law")
        return control(self, k, feedback)  # type: ignore[arg-type]

    monkeypatch.setattr(AxesController, "control", failing)
    spec = load_trial("hapticmaster-pd-gms").with_overrides(duration=0.1)
    out = tmp_path / f"{engine}.mcap"
    with pytest.raises(RuntimeError, match="a defect in the law"):
        if engine == "bus":
            run_trial(spec, output=out)
        else:
            run_direct(prepare_trial(spec, output=out), record=True)
    rec = read_recording(out)
    assert len(rec.cycles) == 40 and rec.cycles["cycle"][-1] == 39
    outcome = recorded_outcome(rec.metadata)
    assert outcome.kind is OutcomeKind.ABORTED and outcome.cycles == 40
    assert "RuntimeError: a defect in the law" in outcome.describe()
    assert "after 40 of 250 cycles" in outcome.describe()
