"""The points of a sweep: the grid's product times the seeds, with their random draws.

Order: the grid axes in file order, the first outermost, the seeds innermost; ``index`` counts
0..N-1 in that order. A point's ``key`` is the JSON of its grid values and seed (keys sorted,
so reordering the axes keeps it): it names the point whatever order the points run in, and a
results file is resumed by it. The random values are not part of the key; they follow from it:
each is drawn by a generator seeded with (``draw_seed``, the point's seed, the key's name), so
it depends neither on the order the points run in nor on the grid values (at one seed every
grid point sees the same draw: common random numbers) nor on the other random keys.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.sweep.spec import Draw, Sweep

__all__ = ["Point", "draw", "point_key", "sweep_points"]


@dataclass(frozen=True)
class Point:
    """One point of a sweep.

    :param index: its place in the sweep's order, 0..N-1.
    :param key: the JSON of its grid values and seed (identifies it across runs).
    :param values: sweep key -> value, in :meth:`Sweep.swept_keys` order (grid, ``seed``, random).
    """

    index: int
    key: str
    values: Mapping[str, Any]

    @property
    def seed(self) -> int:
        """The point's seed (the trial's ``seed``)."""
        return int(self.values["seed"])


def point_key(grid_values: Mapping[str, Any], seed: int) -> str:
    """The key of the point with these grid values and seed: compact JSON, keys sorted."""
    return json.dumps(
        {**grid_values, "seed": seed}, sort_keys=True, separators=(",", ":"), default=str
    )


def draw(d: Draw, draw_seed: int, seed: int) -> float:
    """The value of random key ``d`` at a point of ``seed``."""
    digest = hashlib.sha256(d.key.encode("utf-8")).digest()
    words = [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]
    rng = np.random.default_rng(np.random.SeedSequence([draw_seed, seed, *words]))
    return d.sample(rng)


def sweep_points(sweep: Sweep) -> list[Point]:
    """Every point of ``sweep``, in order."""
    keys = [a.key for a in sweep.grid]
    combos = itertools.product(*(a.values for a in sweep.grid), sweep.seeds)
    points = []
    for index, (*values, seed) in enumerate(combos):
        grid = dict(zip(keys, values, strict=True))
        drawn = {d.key: draw(d, sweep.draw_seed, seed) for d in sweep.random}
        points.append(Point(index, point_key(grid, seed), {**grid, "seed": seed, **drawn}))
    return points
