"""How long a drive waits between two SYNCs on this host: the figure behind the drive's default
SYNC-loss limit 0x2000.

A producer process sends SYNC on udp_loopback on a 1 ms grid (sleeping to each deadline, as a
real-time master does); this process receives them and takes their kernel arrival stamps. With
``--load N``, N busy processes compete for the cores (a loaded host: other trials, a build).
Prints the gap percentiles [ms] and how many gaps exceed 3 periods (the old default limit) and
100 periods (the default now).

    python bench/bench_sync_gaps.py [--seconds S] [--load N] [--period-ms P]
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import can

from hil.bus import BusConfig

SYNC = can.Message(arbitration_id=0x080, data=b"", is_extended_id=False)


def produce(config: BusConfig, period: float, seconds: float) -> None:
    """SYNC every ``period`` [s] for ``seconds``, on the grid (no burst after a late one)."""
    with config.open() as bus:
        start = time.monotonic()
        k = 0
        while True:
            now = time.monotonic()
            if now - start > seconds:
                return
            k = max(k + 1, int((now - start) / period))
            time.sleep(max(0.0, start + k * period - time.monotonic()))
            bus.send(SYNC)


def burn(stop: float) -> None:
    """Keep a core busy until ``stop`` [s, monotonic]."""
    x = 0
    while time.monotonic() < stop:
        x += 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--load", type=int, default=0, help="busy processes alongside")
    parser.add_argument("--period-ms", type=float, default=1.0)
    args = parser.parse_args()
    period = args.period_ms * 1e-3
    config = BusConfig.for_trial()
    with config.open() as bus:
        end = time.monotonic() + args.seconds + 1.0
        burners = [multiprocessing.Process(target=burn, args=(end,)) for _ in range(args.load)]
        producer = multiprocessing.Process(target=produce, args=(config, period, args.seconds))
        for process in (*burners, producer):
            process.start()
        stamps: list[float] = []
        while time.monotonic() < end:
            msg = bus.recv(timeout=0.5)
            if msg is not None and msg.arbitration_id == 0x080:
                stamps.append(msg.timestamp)
        for process in (producer, *burners):
            process.join()
    gaps = sorted((b - a) * 1e3 for a, b in itertools.pairwise(stamps))
    if not gaps:
        raise SystemExit("no SYNC received")

    def quantile(q: float) -> float:
        return gaps[min(len(gaps) - 1, int(q * len(gaps)))]

    print(f"SYNC every {args.period_ms:g} ms for {args.seconds:g} s, {args.load} busy processes")
    print(f"gaps: {len(gaps)}, median {statistics.median(gaps):.3f} ms, p99 {quantile(0.99):.3f}")
    print(f"      p99.9 {quantile(0.999):.3f} ms, max {gaps[-1]:.3f} ms")
    for limit in (3, 20, 100):
        over = sum(gap > (limit + 0.5) * args.period_ms for gap in gaps)
        print(f"gaps over {limit} periods (+1/2): {over}")


if __name__ == "__main__":
    main()
