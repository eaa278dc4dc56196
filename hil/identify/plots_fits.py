"""Pictures of the fits an engineer checks: the presliding loop with its Maxwell-slip fits, an
FRF (magnitude, phase, coherence), the rigid-body fit's force over time and its residual."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from hil.identify.frf_fit import Frf, PreslidingFrfFit
from hil.identify.presliding_fit import MaxwellSlipFit
from hil.identify.rigid_body_fit import RigidBodyFit, filter_record
from hil.plots import style

__all__ = ["plot_frf", "plot_hysteresis", "plot_rigid_body"]


def plot_hysteresis(
    displacement: ArrayLike,
    force: ArrayLike,
    fits: Sequence[MaxwellSlipFit],
    path: Path,
    fmt: str = "png",
) -> Path:
    """The measured presliding loop, force [N] over displacement from rest [µm], with the loop
    each fit simulates along the same displacement; returns ``path``."""
    x = np.asarray(displacement, dtype=float)
    x = x - x[0]
    f = np.asarray(force, dtype=float)
    fig, ax = style.figure()
    ax.plot(x * style.MICROMETRES, f, color=style.colour(7), lw=1.0, label="measured")
    for i, fit in enumerate(fits):
        label = (
            f"{fit.method}, {len(fit.stiffnesses)} elements "
            f"(residual {fit.residual:.1%} of {fit.force_range:.3g} N)"
        )
        ax.plot(x * style.MICROMETRES, fit.forces(x), color=style.colour(i), lw=1.2, label=label)
    ax.set_xlabel("displacement from rest [µm]")
    ax.set_ylabel("friction force [N]")
    ax.set_title("presliding hysteresis loop")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    return style.save(fig, path, fmt)


def plot_frf(
    frf: Frf,
    path: Path,
    fmt: str = "png",
    *,
    resonances: Sequence[float] = (),
    model: PreslidingFrfFit | None = None,
    title: str = "frequency response",
    unit: str = "m/N",
) -> Path:
    """Magnitude [dB], phase [deg] and coherence over log frequency, three stacked axes, the
    ``resonances`` [Hz] marked, an optional fitted model drawn over it; returns ``path``."""
    fig, axes = style.grid(3, sharex=True, size=(style.SIZE[0], 7.0))
    magnitude, phase, coherence = axes[0, 0], axes[1, 0], axes[2, 0]
    f = frf.frequency
    magnitude.semilogx(f, frf.magnitude_db(), color=style.colour(0), lw=1.0, label="measured")
    phase.semilogx(f, frf.phase_deg(), color=style.colour(0), lw=1.0)
    coherence.semilogx(f, frf.coherence, color=style.colour(0), lw=1.0)
    if model is not None:
        h = model.measured_response(f)
        label = (
            f"1/(m s² + c s + k): m {model.mass:.3g} kg, c {model.damping:.3g} N s/m, "
            f"k {model.stiffness:.3g} N/m, delay {model.delay * 1e3:.3g} ms"
        )
        magnitude.semilogx(f, 20 * np.log10(np.abs(h)), color=style.colour(1), lw=1.2, label=label)
        phase.semilogx(f, np.degrees(np.unwrap(np.angle(h))), color=style.colour(1), lw=1.2)
    for r in resonances:
        for ax in (magnitude, phase, coherence):
            ax.axvline(r, color=style.colour(3), lw=0.8, ls="--")
        magnitude.annotate(
            f"{r:.1f} Hz", (r, 1.0), xycoords=("data", "axes fraction"), va="top", fontsize="small"
        )
    magnitude.set_ylabel(f"|H| [dB {unit}]")
    phase.set_ylabel("phase [deg]")
    coherence.set_ylabel("coherence [-]")
    coherence.set_ylim(0.0, 1.05)
    coherence.set_xlabel("frequency [Hz]")
    magnitude.set_title(title)
    for ax in (magnitude, phase, coherence):
        ax.grid(True, which="both", alpha=0.3)
    magnitude.legend(loc="lower left", fontsize="small")
    return style.save(fig, path, fmt)


def plot_rigid_body(
    t: ArrayLike,
    position: ArrayLike,
    force: ArrayLike,
    fit: RigidBodyFit,
    path: Path,
    fmt: str = "png",
) -> Path:
    """The filtered measured force and the fitted model's over time [s], and the residual on
    the samples the fit used; returns ``path``."""
    record = filter_record(t, position, force, cutoff=fit.cutoff)
    model = fit.model(record.velocity, record.acceleration)
    fig, axes = style.grid(2, sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    top.plot(record.time, record.force, color=style.colour(7), lw=1.0, label="measured (filtered)")
    top.plot(
        record.time,
        model,
        color=style.colour(0),
        lw=1.0,
        label=(
            f"m {fit.mass:.3g} kg, Fv {fit.viscous:.3g} N s/m, Fc {fit.coulomb:.3g} N, "
            f"offset {fit.offset:.3g} N"
        ),
    )
    used = record.used
    residual = np.where(used, record.force - model, np.nan)
    bottom.plot(record.time, residual, color=style.colour(3), lw=0.8)
    top.set_ylabel("force [N]")
    bottom.set_ylabel("residual [N]")
    bottom.set_xlabel("time [s]")
    top.set_title(f"rigid-body fit (RMS residual {fit.residual:.3g} N, {fit.samples_used} samples)")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    top.legend(loc="upper right", fontsize="small")
    return style.save(fig, path, fmt)
