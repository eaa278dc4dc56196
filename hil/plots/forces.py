"""The force terms of a trial against the plant's truth: what the controller commanded (inertia
feedforward, friction compensation, feedback, total, from ``/controller/cycle``) over the force
the emulated drive applied, and the friction compensation over the plant's true friction (from
``/drive/truth``, when the recording has it). Forces in N at the nut, times in s.
"""

from __future__ import annotations

from typing import Final

from matplotlib.figure import Figure

from hil.plots import style
from hil.plots.series import AxisSeries
from hil.recording.schemas import TRUTH_TOPIC

__all__ = ["NO_TRUTH", "TERMS", "force_figure"]

TERMS: Final = (
    ("u_inertia", "inertia feedforward"),
    ("u_friction", "friction compensation"),
    ("u_feedback", "feedback"),
    ("u_total", "total commanded"),
)
"""The controller's force columns drawn, with their legend text."""
NO_TRUTH: Final = f"no {TRUTH_TOPIC} in this recording: the plant's true forces are unknown"
"""What the truth panels say when the recording has no drive truth (e.g. a real drive)."""


def force_figure(axis: AxisSeries, title: str = "") -> Figure:
    """Top: the commanded force terms [N] and the applied force; bottom: the friction
    compensation [N] against the plant's true friction force."""
    fig, axes = style.grid(2, 1, size=(9.0, 5.4), sharex=True)
    terms, friction = axes[0, 0], axes[1, 0]
    c, truth = axis.cycles, axis.truth
    if truth is not None:  # underneath the commanded terms
        terms.plot(truth["t"], truth["applied_force"], color="0.65", linewidth=0.8,
                   label="applied (truth)")  # fmt: skip
        friction.plot(truth["t"], truth["friction_force"], color="black", linewidth=1.6,
                      alpha=0.45, label="plant friction (truth)")  # fmt: skip
    for index, (column, text) in enumerate(TERMS):
        terms.plot(c["t"], c[column], color=style.colour(index), linewidth=0.8, label=text)
    friction.plot(c["t"], c["u_friction"], color=style.colour(1), linewidth=0.9,
                  label="friction compensation")  # fmt: skip
    if truth is None:
        for ax in (terms, friction):
            ax.text(0.5, 0.5, NO_TRUTH, transform=ax.transAxes, ha="center", va="center",
                    fontsize="small", color="tab:red")  # fmt: skip
    terms.set_ylabel("force [N]")
    friction.set_ylabel("friction force [N]")
    friction.set_xlabel("time [s]")
    for ax in (terms, friction):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    terms.set_title(title or "force terms")
    return fig
