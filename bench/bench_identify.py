"""How long ``hil identify rigid-body`` takes on a CSV record of 25k rows (10 s at 2500 Hz).

Writes a synthetic record (a multi-sine motion in both directions, the HapticMaster z axis's
mass, viscous and Coulomb friction, its position quantised to encoder counts, 0.5 N force
noise) to a temporary CSV, then times :func:`read_record_csv` and :func:`fit_rigid_body` on it.
Prints the median milliseconds of several repeats of each.

    python bench/bench_identify.py [--rows N] [--repeats R]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hil.identify.rigid_body_fit import fit_rigid_body, read_record_csv

RATE = 2500.0  # Hz
COUNT = 0.0102 / 2000  # m, encoder count of the HapticMaster (lead / counts per revolution)


def write_record(path: Path, rows: int) -> None:
    """The synthetic record (see the module docstring) as time,position,force in s, m, N."""
    t = np.arange(rows) / RATE
    parts = ((0.02, 0.5, 0.0), (0.005, 2.3, 0.4), (0.002, 5.1, 1.0))  # m, Hz, rad
    q = sum(amp * np.sin(2 * math.pi * f * t + ph) for amp, f, ph in parts)
    v = sum(amp * 2 * math.pi * f * np.cos(2 * math.pi * f * t + ph) for amp, f, ph in parts)
    a = sum(
        -amp * (2 * math.pi * f) ** 2 * np.sin(2 * math.pi * f * t + ph) for amp, f, ph in parts
    )
    force = 22.0 * a + 150.0 * v + 33.0 * np.sign(v) + 2.0
    force = force + np.random.default_rng(1).normal(0.0, 0.5, rows)
    q = np.round(q / COUNT) * COUNT
    table = np.column_stack([t, q, force])
    np.savetxt(path, table, delimiter=",", header="time,position,force", comments="", fmt="%.17g")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=25000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print(f"python {platform.python_version()}, {os.cpu_count()} cores, {args.rows} rows")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "record.csv"
        write_record(path, args.rows)
        reads, fits = [], []
        for _ in range(args.repeats):
            start = time.perf_counter()
            t, q, f = read_record_csv(path)
            reads.append(time.perf_counter() - start)
            start = time.perf_counter()
            fit = fit_rigid_body(t, q, f)
            fits.append(time.perf_counter() - start)
    print(f"read_record_csv: median {1e3 * statistics.median(reads):.1f} ms")
    print(f"fit_rigid_body:  median {1e3 * statistics.median(fits):.1f} ms")
    print(
        f"fit: mass {fit.mass:.3f} kg, viscous {fit.viscous:.2f} N s/m, "
        f"coulomb {fit.coulomb:.3f} N, offset {fit.offset:.3f} N, {fit.samples_used} rows"
    )


if __name__ == "__main__":
    main()
