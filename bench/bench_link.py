"""The CAN link across two processes on udp_loopback: lockstep speed and real-time timing.

Starts ``python -m hil drive`` (HapticMaster preset) as its own process, runs a PD trial through
the CiA 402 link and prints, for lockstep, the median cycles per second of several runs and the
real-time factor at 2500 Hz; for real time, missed deadlines and SYNC jitter percentiles.

    python bench/bench_link.py [--cycles N] [--repeats R] [--realtime-seconds S] [--plan NAME]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hil.bus import BusConfig
from hil.link.cyclic import Mode
from hil.link.pdo_plan import PLANS
from tests.bench_support import drive_process, pd_trial

RATE = 2500.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--realtime-seconds", type=float, default=60.0)
    parser.add_argument("--plan", choices=sorted(PLANS), default="standard")
    args = parser.parse_args()
    plan = PLANS[args.plan]
    config = BusConfig.for_trial()
    with drive_process(config, "hapticmaster-z", seed=1), config.open() as bus:
        rates, lost = [], 0
        for _ in range(args.repeats):
            _, stats, _ = pd_trial(bus, args.cycles, plan=plan)
            rates.append(stats.cycles_per_second)
            lost += stats.lost_feedback
        med = statistics.median(rates)
        print(
            f"lockstep, {args.plan} PDOs, 2 processes, udp_loopback: {med:7.0f} cycles/s "
            f"median of {args.repeats} x {args.cycles} "
            f"({med / RATE:4.2f}x real time at {RATE:g} Hz; lost feedback {lost})"
        )
        if args.realtime_seconds > 0:
            cycles = int(args.realtime_seconds * RATE)
            _, rt, _ = pd_trial(bus, cycles, plan=plan, mode=Mode.REALTIME)
            period = 1.0 / RATE
            print(
                f"realtime {RATE:g} Hz for {args.realtime_seconds:g} s: "
                f"{rt.cycles} cycles, missed deadlines {rt.missed_deadlines} "
                f"({100 * rt.missed_deadlines / max(rt.cycles, 1):.3f} %), lost feedback "
                f"{rt.lost_feedback}; |SYNC jitter| p50 {1e6 * rt.jitter_percentile(50):.1f} "
                f"us, p99 {1e6 * rt.jitter_percentile(99):.1f} us "
                f"({100 * rt.jitter_percentile(99) / period:.1f} % of the period), "
                f"max {1e6 * rt.jitter_percentile(100):.1f} us"
            )


if __name__ == "__main__":
    main()
