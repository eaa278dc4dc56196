"""Set-up of a local sweep worker process (a Dask worker preload: ``dask_setup`` runs in the
worker's main thread as it starts).

A terminal's Ctrl-C goes to its whole foreground process group, the local workers included;
they ignore it, so that the sweep's own process stops the points in flight at a cycle boundary
(:mod:`hil.sweep.cluster`) instead of the workers dying under them.
"""

from __future__ import annotations

import signal
from typing import Any


def dask_setup(worker: Any) -> None:
    """Ignore SIGINT in this worker process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
