"""How fast lockstep trials run: one alone (both cores), and two at once, each pinned to a core.

Runs the shipped HapticMaster PD + GMS trial (12 s simulated, recorded, emulated drive as its
own process) through ``hil run`` and reads its speed from the recording (the ``"run"``
metadata: the cycle loop alone, set-up and the final analysis excluded). Alone it polls (spin
window 2 ms) on the two cores; in the parallel case two trials run together, each pinned to its
own core with the spin window 0, as ``hil reproduce --jobs 2`` runs them on two cores. Prints
the medians of ``--repeats`` runs.

    python bench/bench_trials.py [--repeats R] [--trial NAME]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from hil.recording.reader import read_recording
from hil.recording.run_summary import recorded_real_time_factor


def _start(trial: str, out: Path, core: int | None) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "hil", "run", trial, "--out", str(out), "--force"]
    if core is not None:
        cmd += ["--spin-window", "0"]
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=None if core is None else (lambda: os.sched_setaffinity(0, {core})),
    )


def _factor(process: subprocess.Popen[str], out: Path) -> float:
    output, _ = process.communicate()
    if process.returncode != 0:
        raise SystemExit(f"trial failed:\n{output}")
    factor = recorded_real_time_factor(read_recording(out).metadata)
    if not math.isfinite(factor):
        raise SystemExit(f"{out}: no real-time factor in its 'run' metadata")
    return factor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--trial", default="hapticmaster-pd-gms")
    args = parser.parse_args()
    cores = sorted(os.sched_getaffinity(0))
    alone, parallel = [], []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for k in range(args.repeats):
            out = folder / f"alone{k}.mcap"
            alone.append(_factor(_start(args.trial, out, None), out))
            if len(cores) >= 2:
                outs = [folder / f"p{k}-{c}.mcap" for c in cores[:2]]
                pair = [_start(args.trial, o, c) for o, c in zip(outs, cores[:2], strict=True)]
                parallel += [_factor(p, o) for p, o in zip(pair, outs, strict=True)]
    print(
        f"{args.trial}, lockstep, recorded: alone {statistics.median(alone):.2f}x real time "
        f"(median of {len(alone)}: {', '.join(f'{x:.2f}' for x in alone)})"
    )
    if parallel:
        print(
            f"two at once, one per core: {statistics.median(parallel):.2f}x real time each "
            f"(median of {len(parallel)}), {2 * statistics.median(parallel):.2f}x together"
        )


if __name__ == "__main__":
    main()
