"""What a sweep costs: the direct engine against the lockstep engine, and Dask workers.

1. One trial (default the shipped HapticMaster PD + GMS, 12 s simulated) on the lockstep
   engine (controller here, emulated drive process, CAN over udp_loopback; it always
   records) and on the direct engine (one process, no bus), recorded and not (a sweep point's
   default), interleaved, ``--repeats`` times: the cycle loop's speed (real-time factor) and
   the whole trial's wall time (set-up, the emulated drive's start, the recording and the
   analysis included), medians, and their ratios.
2. Plant cycles per second of one direct-engine worker (the cycle loop of one point).
3. A sweep of ``--points`` points (the trial at that many seeds, ``--duration`` s each) on a
   local Dask cluster of one worker and of two, interleaved: the wall time from submitting to
   the last result (the cluster's start-up excluded, printed apart), medians, the speed-up.
4. What that predicts: a point of the whole trial costs the sweep's point scaled to its
   length; N points on W workers, N / W points each, plus the per-point overhead of 3.

    python bench/bench_sweep.py [--repeats R] [--points N] [--duration S] [--trial NAME]
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import tempfile
import time
from pathlib import Path

from hil.sweep.cluster import available_cores, dask_client, run_tasks
from hil.sweep.point import Engine, PointOutcome, PointTask, run_point
from hil.trial.spec import load_trial


def _trial(trial: str, engine: Engine, folder: Path | None, k: int) -> PointOutcome:
    spec = load_trial(trial)
    output = None if folder is None else folder / f"{engine}-{k}.mcap"
    task = PointTask(k, f"{engine}-{k}", spec, engine, output)
    outcome = run_point(task)
    if outcome.status != "ok":
        raise SystemExit(f"{engine} trial failed: {outcome.error}")
    return outcome


def _sweep(workers: int, trial: str, points: int, duration: float) -> tuple[float, float, float]:
    """(cluster start-up [s], submit-to-last-result [s], median point wall time [s])."""
    spec = load_trial(trial).with_overrides(duration=duration)
    tasks = [PointTask(i, str(i), spec.with_overrides(seed=i + 1), "direct") for i in range(points)]
    walls: list[float] = []
    started = time.perf_counter()
    with dask_client(None, workers, "direct", dashboard=False) as client:
        up = time.perf_counter() - started
        begin = time.perf_counter()
        run_tasks(client, tasks, lambda o: walls.append(o.wall_time_s))
        span = time.perf_counter() - begin
    if len(walls) != points:
        raise SystemExit("a sweep point was lost")
    return up, span, statistics.median(walls)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--trial", default="hapticmaster-pd-gms")
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--duration", type=float, default=4.0)
    args = parser.parse_args()
    print(f"host {platform.node()}: {available_cores()} cores, {platform.platform()}")

    variants: dict[str, tuple[Engine, bool]] = {
        "lockstep": ("lockstep", True),  # a lockstep trial always records
        "direct, recorded": ("direct", True),
        "direct, not recorded (a sweep point)": ("direct", False),
    }
    rtfs: dict[str, list[float]] = {name: [] for name in variants}
    walls: dict[str, list[float]] = {name: [] for name in variants}
    cycles, rate = 0, math.nan
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for k in range(args.repeats):
            for name, (engine, recorded) in variants.items():
                outcome = _trial(args.trial, engine, folder if recorded else None, k)
                rtfs[name].append(outcome.real_time_factor)
                walls[name].append(outcome.wall_time_s)
                cycles, rate_hz = outcome.cycles, outcome.metrics["rate_hz"]
                rate = float(rate_hz) if isinstance(rate_hz, int | float) else math.nan
    med = statistics.median
    print(f"\n{args.trial}, {cycles} cycles, medians of {args.repeats} interleaved runs:")
    for name in variants:
        print(
            f"  {name + ':':38} cycle loop {med(rtfs[name]):6.2f}x real time, "
            f"trial {med(walls[name]):5.2f} s"
        )
    lock_rtf, lock_wall = med(rtfs["lockstep"]), med(walls["lockstep"])
    for name in list(variants)[1:]:
        print(
            f"  {name} against lockstep: cycle loop x{med(rtfs[name]) / lock_rtf:.2f}, "
            f"whole trial x{lock_wall / med(walls[name]):.2f} (goal: 10x)"
        )
    direct_rtf = med(rtfs["direct, not recorded (a sweep point)"])
    print(f"  one direct worker: {direct_rtf * rate:,.0f} plant cycles/s")

    ups: list[float] = []
    one: list[float] = []
    two: list[float] = []
    per_point: list[float] = []
    for _ in range(args.repeats):
        for workers, spans in ((1, one), (2, two)):
            up, span, point = _sweep(workers, args.trial, args.points, args.duration)
            ups.append(up)
            spans.append(span)
            per_point.append(point)
    print(
        f"\nsweep of {args.points} points x {args.duration:g} s (direct), medians of "
        f"{args.repeats} interleaved runs (cluster start-up {med(ups):.1f} s, excluded):"
    )
    print(f"  1 worker:  {med(one):6.2f} s")
    print(f"  2 workers: {med(two):6.2f} s   speed-up x{med(one) / med(two):.2f}")
    point = med(per_point)
    overhead = max(0.0, med(one) / args.points - point)
    print(f"  per point: {point:.2f} s of work, {overhead:.3f} s of scheduling and transfer")
    n, w = 10_000, 100
    full = point * cycles / (args.duration * rate)  # a sweep point of the whole trial
    predicted = math.ceil(n / w) * (full + overhead)
    print(
        f"  predicted: {n} points of the full {args.trial} on {w} such workers: "
        f"{n // w} points each x {full + overhead:.1f} s = {predicted / 60:.0f} min "
        f"(+ start-up; more if the scheduler's ~1 ms per task or the network binds)"
    )


if __name__ == "__main__":
    main()
