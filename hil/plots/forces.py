"""The force terms of a trial against the plant's truth, in three panels over time: the total
the controller commanded over the force the emulated drive applied (``/drive/truth``, when the
recording has it); each term of the command (feedforward, friction compensation, feedback and
the extra terms such as 000's disturbance observer, from ``/controller/cycle``: they add up to
the total); and the friction compensation over the plant's true friction. Forces in N at the
nut, times in s. A truth curve is drawn wide and light beneath the command it is compared
with, so that neither hides the other.
"""

from __future__ import annotations

from typing import Final

import numpy as np
from matplotlib.figure import Figure

from hil.plots import style
from hil.plots.series import AxisSeries
from hil.recording.schemas import TRUTH_TOPIC

__all__ = ["FEEDFORWARD", "NO_TRUTH", "TERMS", "force_figure"]

FEEDFORWARD: Final = {
    "inertia": "inertia feedforward (m a)",
    "ptc": "PTC feedforward (nominal plant's inverse)",
}
"""Legend text of ``u_inertia`` by the trial's feedforward kind."""
TERMS: Final[tuple[tuple[str, str, str], ...]] = (
    ("u_inertia", "inertia feedforward", style.colour(0)),
    ("u_friction", "friction compensation", style.colour(1)),
    ("u_feedback", "feedback", style.colour(2)),
    ("u_extra", "extra terms (disturbance observer)", style.colour(4)),
)
"""The controller's terms of the total (``u_total`` is their sum) with their legend text and
colour; the extra terms are drawn when a trial has any. They are drawn widest range first, so
that none covers a smaller one."""
NO_TRUTH: Final = f"no {TRUTH_TOPIC} in this recording: the plant's true forces are unknown"
"""What the truth panels say when the recording has no drive truth (e.g. a real drive)."""

_TRUTH_LINE: Final = {"linewidth": 2.4, "alpha": 0.5, "solid_capstyle": "butt"}


def force_figure(axis: AxisSeries, title: str = "", *, feedforward: str = "inertia") -> Figure:
    """Top: the total commanded force [N] over the applied force; middle: the terms of the
    total; bottom: the friction compensation over the plant's true friction force.

    :param feedforward: the trial's feedforward kind (``inertia`` or ``ptc``), for the legend.
    """
    fig, axes = style.grid(3, 1, size=(9.0, 7.4), sharex=True)
    total, terms, friction = axes[0, 0], axes[1, 0], axes[2, 0]
    c, truth = axis.cycles, axis.truth
    if truth is not None:  # beneath what is compared with it
        total.plot(truth["t"], truth["applied_force"], color="0.45", label="applied (truth)",
                   **_TRUTH_LINE)  # fmt: skip
        friction.plot(truth["t"], truth["friction_force"], color="black",
                      label="plant friction (truth)", **_TRUTH_LINE)  # fmt: skip
    total.plot(c["t"], c["u_total"], color=style.colour(3), linewidth=0.7,
               label="total commanded")  # fmt: skip
    drawn = [term for term in TERMS if term[0] != "u_extra" or np.any(c["u_extra"])]
    drawn.sort(key=lambda term: -float(np.ptp(c[term[0]])) if len(c) else 0.0)
    for column, text, colour in drawn:  # the widest beneath, so that a small term shows
        if column == "u_inertia":
            text = FEEDFORWARD.get(feedforward, "feedforward")
        terms.plot(c["t"], c[column], color=colour, linewidth=0.8, label=text)
    friction.plot(c["t"], c["u_friction"], color=TERMS[1][2], linewidth=0.9,
                  label="friction compensation")  # fmt: skip
    if truth is None:
        for ax in (total, friction):
            ax.text(0.5, 0.5, NO_TRUTH, transform=ax.transAxes, ha="center", va="center",
                    fontsize="small", color="tab:red")  # fmt: skip
    total.set_ylabel("force [N]")
    terms.set_ylabel("terms [N]")
    friction.set_ylabel("friction force [N]")
    friction.set_xlabel("time [s]")
    for ax in (total, terms, friction):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    total.set_title(title or "force terms")
    return fig
