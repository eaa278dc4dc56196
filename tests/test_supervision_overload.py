"""A deliberately overloaded host: the controller of a realtime trial over the bus loses the CPU
at random moments, and the trial ends by a trip of the controller side's supervision, with the
axis (the emulated drive's ground truth) within the following-error limit all along and never
by the drive's position limit (EMCY 0x8612) or any other fault of the drive.

The starvation: this test stops the ``hil run`` process (the controller; the emulated drive is
its child, another process that keeps running) with SIGSTOP for 25-35 ms every 20-60 ms and
lets it go on with SIGCONT. Stopping the process is decisive where CPU hogs are not: a hog
shares the cores with the drive too and, on a host already loaded, adds to a load of unknown
size; a stopped process gets no CPU at all, whatever else runs. Each stop is longer than 5
periods of the 250 Hz loop (the missed-deadline limit: 7 to 9 deadlines missed in a row) and
well shorter than the drive's SYNC watchdog (20 periods, 80 ms: a stop that oversleeps on a
loaded host still leaves it tens of ms), so the controller side must trip before the drive
would; on a host too loaded to hold 250 Hz at all, it trips anyway, on its own deadlines (the
pre-flight is skipped: on a loaded host it refuses 250 Hz before the trial starts). The
000 ball screw's PID runs at 250 Hz here (stable, 0.26 mm peak error; its 2000 Hz preset
rate would leave the drive's watchdog 10 ms, below a stop that decides the controller's trip).
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hil.recording import read_recording
from hil.reference.factory import build_reference
from hil.trial.spec import load_trial

REPO = Path(__file__).resolve().parents[1]
TRIAL = "ballscrew-x-pid-none"
RATE = 250.0
QUICK_STOP = bytes.fromhex("2b40600002000000")  # SDO download 0x6040 = 0x0002 (node 1)
SHUTDOWN = bytes.fromhex("2b40600006000000")


def _starve(proc: subprocess.Popen[str], out: Path, seed: int = 1) -> int:
    """Stop and continue ``proc`` at random moments, from when it opens its recording ``out``
    (its imports done: the trial starts) until it ends; returns the stops."""
    rng = random.Random(seed)
    stops = 0
    deadline = time.monotonic() + 60.0
    while proc.poll() is None and not out.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(rng.uniform(0.02, 0.06))
        try:
            os.kill(proc.pid, signal.SIGSTOP)
        except ProcessLookupError:
            break
        try:
            time.sleep(rng.uniform(0.025, 0.035))
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGCONT)
        stops += 1
    return stops


def test_a_starved_realtime_controller_trips_on_its_side_with_the_axis_within_its_limit(
    tmp_path: Path,
) -> None:
    out = tmp_path / "starved.mcap"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    args = [
        sys.executable, "-m", "hil", "run", TRIAL, "--mode", "realtime", "--rate", str(RATE),
        "--duration", "5", "--out", str(out), "--skip-realtime-preflight",
    ]  # fmt: skip
    proc = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=REPO
    )
    try:
        stops = _starve(proc, out)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGCONT)
            proc.kill()
            proc.wait()
    assert stops > 0, stderr
    assert proc.returncode == 1, stderr
    assert "supervision: " in stderr.strip().splitlines()[-1], stderr  # the last line: why
    recording = read_recording(out)
    aborted = recording.metadata["run"]["aborted"]
    assert aborted.startswith("supervision: ") and "drive faulted" not in aborted, aborted
    emergencies = [e.message for e in recording.log if "EMCY" in e.message]
    assert not emergencies, emergencies  # no position limit (0x8612), no SYNC loss: no fault
    # the quick stop, then the disable
    frames = recording.frames
    sdo = [bytes(frames["data"][i]) for i in range(len(frames)) if frames["id"][i] == 0x601]
    assert QUICK_STOP in sdo and SHUTDOWN in sdo[sdo.index(QUICK_STOP) :]
    # the axis, as the drive's truth has it: within the limit of the reference up to the
    # trip, and of where the reference was at the trip while it stops
    resolved = json.loads(recording.metadata["trial"]["resolved"])
    limit = resolved["limits"]["following_error"]
    spec = load_trial(TRIAL)
    reference = build_reference(spec.reference_kind, spec.reference, spec.source)
    tripped_at = int(aborted.rsplit("at cycle ", 1)[1]) / RATE
    truth = recording.truth
    t, x = truth["t"], truth["motor_position"]
    assert len(t) > 0 and t[-1] >= tripped_at
    target = np.array([reference.sample(min(ti, tripped_at)).position for ti in t])
    assert np.max(np.abs(target - x)) <= limit, (np.max(np.abs(target - x)), limit)
