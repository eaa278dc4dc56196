"""How long one ``step()`` of the GMS friction model takes, one element set and one per direction.

Both models carry the HapticMaster z axis's friction (002 Tables 5.1 and 6.1, 4 elements, the
emulator's presliding damping, from ``drive_emulator/presets/hapticmaster-z.toml``); the
directional one adds a negative-direction element set with other stiffnesses (assumed, for the
timing only). Two velocity sequences at the plant's 100 us sub-step: a 1 Hz sine of 20 mm/s
amplitude (mostly sliding, a reversal every 0.5 s) and a 50 Hz dither of 1 um (all presliding,
the stick update on every element). Prints the median microseconds per step of several repeats
and the ratio directional / one set, measured in this one run.

    python bench/bench_friction.py [--steps N] [--repeats R]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from drive_emulator.presets import load_preset
from friction import FrictionModel, GMSElementParams, GMSFriction

DT = 1e-4  # s, the HapticMaster's sub-step (2500 Hz x 4)
NEGATIVE = [  # assumed negative-direction set: other stiffnesses, other fractions
    GMSElementParams(6.0e6, 0.31),
    GMSElementParams(1.2e6, 0.21),
    GMSElementParams(1.5e5, 0.33),
    GMSElementParams(3.0e4, 0.15),
]


def one_set() -> GMSFriction:
    """The emulator's ground truth of the HapticMaster z axis (without the position profile)."""
    friction = load_preset("hapticmaster-z").axis(None).friction
    assert friction.gms is not None and friction.curve is not None
    return friction.gms.model(friction.curve)


def directional() -> GMSFriction:
    """:func:`one_set` with :data:`NEGATIVE` for the negative direction."""
    m = one_set()
    return GMSFriction(m.curve, m.elements, m.attraction, m.presliding_damping, negative=NEGATIVE)


def sliding(steps: int) -> list[float]:
    """A 1 Hz sine, 20 mm/s amplitude [m/s]."""
    return [0.02 * math.sin(2.0 * math.pi * 1.0 * k * DT) for k in range(steps)]


def dither(steps: int) -> list[float]:
    """A 50 Hz position sine of 1 um amplitude, as velocity [m/s]: presliding only."""
    w = 2.0 * math.pi * 50.0
    return [1e-6 * w * math.cos(w * k * DT) for k in range(steps)]


def us_per_step(build: Callable[[], FrictionModel], velocities: list[float]) -> float:
    """Microseconds of wall time per ``step()`` over ``velocities`` from the virgin state."""
    step = build().step
    dt = DT
    start = time.perf_counter()
    for v in velocities:
        step(v, dt)
    return 1e6 * (time.perf_counter() - start) / len(velocities)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print(
        f"host {platform.node()}: {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}; {args.steps} steps of {1e6 * DT:g} us, "
        f"median of {args.repeats}"
    )
    for name, velocities in (("sliding", sliding(args.steps)), ("presliding", dither(args.steps))):
        builds = {"one set": one_set, "directional": directional}
        times: dict[str, list[float]] = {label: [] for label in builds}
        for _ in range(args.repeats):  # interleaved, so that drifting load hits both alike
            for label, build in builds.items():
                times[label].append(us_per_step(build, velocities))
        medians = {label: statistics.median(t) for label, t in times.items()}
        print(
            f"GMS 4 elements, {name:10s}: one set {medians['one set']:5.2f} us/step, "
            f"directional {medians['directional']:5.2f} us/step "
            f"({medians['directional'] / medians['one set']:4.2f}x)"
        )


if __name__ == "__main__":
    main()
