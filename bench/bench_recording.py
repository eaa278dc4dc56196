"""What recording costs a lockstep trial: cycles per second with and without recording.

Runs the HapticMaster PD + GMS trial (emulated drive as its own process, udp_loopback) for
``--duration`` simulated seconds, ``--repeats`` times each way, and prints the median cycle
rate of the cycle loop alone (set-up excluded). "Without" replaces ``Recorder.record`` by a
no-op: the loop does everything else the same, the writer thread idles.

    python bench/bench_recording.py [--duration S] [--repeats R]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from hil.recording.writer import Recorder
from hil.trial.runner import run_trial
from hil.trial.spec import load_trial


def _discard(self: Recorder, topic: str, log_time_ns: int, record: object) -> bool:
    return True


def rate(duration: float, folder: Path, k: int) -> float:
    spec = load_trial("hapticmaster-pd-gms").with_overrides(duration=duration)
    result = run_trial(spec, output=folder / f"run{k}.mcap")
    return result.cycles / result.wall_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=4.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        recorded, bare = [], []
        original = Recorder.record
        for k in range(args.repeats):
            recorded.append(rate(args.duration, folder, 2 * k))
            Recorder.record = _discard  # type: ignore[method-assign]
            try:
                bare.append(rate(args.duration, folder, 2 * k + 1))
            finally:
                Recorder.record = original  # type: ignore[method-assign]
    with_rec, without = statistics.median(recorded), statistics.median(bare)
    print(
        f"lockstep PD+GMS, 2 processes: {without:6.0f} cycles/s without recording, "
        f"{with_rec:6.0f} with (median of {args.repeats}); recording costs "
        f"{100 * (1 - with_rec / without):4.1f} % ({with_rec / 2500:.2f}x real time recorded)"
    )


if __name__ == "__main__":
    main()
