"""Pictures of the friction map, the friction over the position and the break-away ramps
(:mod:`hil.plots.style`: one look; velocities in mm/s, positions in mm, displacements in µm)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from hil.identify.breakaway_fit import BreakawayFit
from hil.identify.friction_map_fit import FrictionMapFit
from hil.plots import style

__all__ = ["plot_breakaway", "plot_friction_map", "plot_friction_position"]


def plot_friction_map(fit: FrictionMapFit, path: Path, fmt: str = "png") -> Path:
    """|friction| [N] over |velocity| [mm/s] (log axis) per direction: the measured points
    (position-corrected) and the fitted Table 5.1 curve."""
    fig, ax = style.figure()
    for i, (name, side) in enumerate((("positive", fit.positive), ("negative", fit.negative))):
        speeds = np.asarray(side.speeds)
        ax.plot(speeds * style.MM_PER_S, side.forces, "o", color=style.colour(i),
                label=f"{name}: measured")  # fmt: skip
        v = np.geomspace(speeds.min(), speeds.max(), 200)
        p = side.values
        ax.plot(v * style.MM_PER_S, side.force(v), "-", color=style.colour(i),
                label=f"{name}: Fc {p['coulomb']:.1f} N, Fs {p['static']:.1f} N, "
                f"Fv {p['viscous']:.0f} N s/m")  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("|velocity| [mm/s]")
    ax.set_ylabel("|friction| [N]")
    ax.set_title("friction map (002 5.1), Table 5.1 model per direction")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return style.save(fig, path, fmt)


def plot_friction_position(fit: FrictionMapFit, path: Path, fmt: str = "png") -> Path:
    """|friction| [N] over the position [mm] at the map's velocity, per direction (002
    figure 5.2)."""
    fig, ax = style.figure()
    for i, sign in enumerate((1, -1)):
        profile = fit.profiles.get(sign)
        if profile is None:
            continue
        ax.plot(profile.positions * style.MILLIMETRES, profile.forces, "-", lw=0.8,
                color=style.colour(i),
                label=f"{'positive' if sign > 0 else 'negative'} at "
                f"{abs(profile.velocity) * style.MM_PER_S:g} mm/s")  # fmt: skip
    ax.set_xlabel("position [mm]")
    ax.set_ylabel("|friction| [N]")
    ax.set_title("friction over the position (002 figure 5.2)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return style.save(fig, path, fmt)


def plot_breakaway(
    position: ArrayLike, force: ArrayLike, fit: BreakawayFit, path: Path, fmt: str = "png"
) -> Path:
    """Every ramp: the applied force [N] over the displacement from its start [µm], and its
    break-away point; below, the break-away forces over the position [mm] (the record's
    ``position`` [m] and applied ``force`` [N])."""
    xs = np.asarray(position, dtype=float)
    fs = np.asarray(force, dtype=float)
    fig, axes = style.grid(2, 1, size=(style.SIZE[0], 7.0))
    top, bottom = axes[0, 0], axes[1, 0]
    for r in fit.ramps:
        x = (xs[r.first : r.end] - r.position) * r.direction
        f = np.abs(fs[r.first : r.end])
        k = r.index - r.first
        keep = x < 3.0 * x[k] if x[k] > 0 else slice(None)
        colour = style.colour(0 if r.direction > 0 else 1)
        top.plot(x[keep] * style.MICROMETRES, f[keep], "-", lw=0.8, color=colour)
        top.plot(x[k] * style.MICROMETRES, r.force, "o", color=colour)
        bottom.plot(r.position * style.MILLIMETRES, r.force, "o", color=colour)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    top.set_xlabel("displacement since the ramp began, in its direction [µm]")
    top.set_ylabel("|applied force| [N]")
    top.set_title("break-away ramps (002 5.2): blue positive, orange negative")
    bottom.set_xlabel("position [mm]")
    bottom.set_ylabel("break-away force [N]")
    return style.save(fig, path, fmt)
