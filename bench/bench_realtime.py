"""What the realtime pre-flight measures on this host, at a few rates.

For each rate, measures the late wake-ups of the realtime loop's wait (as ``hil run --mode
realtime`` does before it starts: :func:`hil.trial.preflight.measure_lateness` in the loop's
host set-up) for ``--seconds``, ``--repeats`` times, and prints the medians of p50, p90, p99
and max over the repeats, how many repeats held the rate, and what the host granted.

    python bench/bench_realtime.py [--rates 100,500,1000,2500,5000] [--seconds 1] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics

from hil.trial.preflight import holds, measure_lateness
from hil.trial.realtime_host import realtime_host


def _us(seconds: float) -> str:
    return f"{seconds * 1e6:9.1f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", default="100,500,1000,2500,5000")
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    cpus = len(os.sched_getaffinity(0))
    with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
        names = [line.split(":", 1)[1].strip() for line in cpuinfo if "model name" in line]
    model = names[0] if names else platform.processor()
    print(f"host: {model}, {cpus} CPUs, Linux {platform.release()}")
    print(f"load average at the start: {os.getloadavg()[0]:.2f}")
    print(f"{'rate':>7} {'held':>5} {'p50 us':>9} {'p90 us':>9} {'p99 us':>9} {'max us':>9}  host")
    for rate in (float(r) for r in args.rates.split(",")):
        runs = []
        for _ in range(args.repeats):
            with realtime_host(rate) as host:
                runs.append(measure_lateness(rate, max(1, round(rate * args.seconds))))
        held = sum(holds(rate, late) for late in runs)
        medians = [
            statistics.median(getattr(r, f) for r in runs)
            for f in ("p50_s", "p90_s", "p99_s", "max_s")
        ]
        print(
            f"{rate:5.0f} Hz {held:>2}/{args.repeats} {' '.join(_us(m) for m in medians)}  "
            f"{host.scheduler.split(' (')[0]}, {'pinned' if host.pinned else 'not pinned'}, "
            f"{'locked' if host.locked else 'not locked'}"
        )


if __name__ == "__main__":
    main()
