"""How fast lockstep trials run: one alone (both cores), and two at once, each pinned to a core.

Runs the shipped HapticMaster PD + GMS trial (12 s simulated, recorded, emulated drive as its
own process) through ``hil run`` and reads its "x real time" line (the cycle loop alone, set-up
and the final analysis excluded). Alone it polls (spin window 2 ms) on the two cores; in the
parallel case two trials run together, each pinned to its own core with the spin window 0, as
``hil reproduce --jobs 2`` runs them on two cores. Prints the medians of ``--repeats`` runs.

    python bench/bench_trials.py [--repeats R] [--trial NAME]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from hil.trial.matrix import REAL_TIME_FACTOR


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


def _factor(process: subprocess.Popen[str]) -> float:
    output, _ = process.communicate()
    found = REAL_TIME_FACTOR.search(output)
    if process.returncode != 0 or found is None:
        raise SystemExit(f"trial failed:\n{output}")
    return float(found.group(1))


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
            alone.append(_factor(_start(args.trial, folder / f"alone{k}.mcap", None)))
            if len(cores) >= 2:
                pair = [_start(args.trial, folder / f"p{k}-{c}.mcap", c) for c in cores[:2]]
                parallel += [_factor(p) for p in pair]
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
