"""What the controller side's supervision costs a cycle: one ``check`` and one ``shape`` of
:class:`hil.control.supervisor.AxisSupervisor` (the HapticMaster's default limits, feedback
within them, so that every check runs to the end), beside one whole cycle of the direct engine
on the shipped ``hapticmaster-pd-gms`` trial (which includes it). Prints the medians of several
repeats in microseconds and their ratio, measured in this one run.

    python bench/bench_supervision.py [--cycles N] [--repeats R]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hil.control.supervisor import AxisSupervisor, default_limits
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.spec import load_trial

H = 1.0 / 2500.0
PEAK, MASS = 837.8, 22.09  # N, kg: the HapticMaster z axis at the nut


def supervision_us(cycles: int) -> float:
    """Microseconds of one check and one shape."""
    limits = default_limits(h=H, peak_force=PEAK, mass=MASS, span=(-0.2, 0.0), peak_velocity=0.1)
    axis = AxisSupervisor(limits, H, PEAK, node_id=1)
    start = time.perf_counter()
    for k in range(cycles):
        axis.check(k, 0.0, 1e-6, 0.01, True, 5.0)
        axis.shape(k, 5.0, 1.0)
    return (time.perf_counter() - start) / cycles * 1e6


def direct_cycle_us(duration: float) -> float:
    """Microseconds of one cycle of the direct engine (no recording)."""
    spec = load_trial("hapticmaster-pd-gms").with_overrides(duration=duration)
    trial = prepare_trial(spec, output=Path("unused-bench.mcap"))
    result = run_direct(trial).result
    return result.wall_time / result.cycles * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    checks = [supervision_us(args.cycles) for _ in range(args.repeats)]
    cycles = [direct_cycle_us(args.cycles * H) for _ in range(args.repeats)]
    check, cycle = statistics.median(checks), statistics.median(cycles)
    print(f"supervision (check + shape)   {check:8.2f} us a cycle (median of {args.repeats})")
    print(f"direct engine cycle           {cycle:8.2f} us a cycle (hapticmaster-pd-gms)")
    print(f"supervision / cycle           {check / cycle:8.1%}")


if __name__ == "__main__":
    main()
