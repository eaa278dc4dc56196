"""Sweep points on Dask's distributed scheduler: a local cluster or an existing one.

By default :func:`dask_client` starts a ``LocalCluster`` of single-threaded worker processes
(one per core for the direct engine; one per pair of cores for the lockstep engine, whose
trials are two processes each); with a scheduler address it joins that cluster (a laptop's,
a SLURM or Kubernetes Dask deployment: the same command). :func:`run_tasks` submits every
point as a task and hands each outcome over as it completes.

Stopping (Ctrl-C in the caller): a Dask ``Event`` that every running point polls at its cycle
boundaries is set, so the trials in flight stop cleanly (their drives disabled, recordings
finished) and come back as stopped points; points not started are cancelled. What finished is
kept by the caller.
"""

from __future__ import annotations

import logging
import os
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from hil.sweep.point import Engine, PointOutcome, PointTask, run_point
from kernel.errors import ConfigError

if TYPE_CHECKING:
    from distributed import Client, Future

__all__ = ["dask_client", "default_workers", "run_tasks"]

STOP_POLL_S = 0.2
"""[s] how often a running point asks the scheduler whether the sweep was stopped."""
STOP_GRACE_S = 30.0
"""[s] how long a stopped sweep waits for its running points to end at a cycle boundary."""


def available_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def default_workers(engine: Engine, cores: int | None = None) -> int:
    """Worker processes of a local cluster: one per core (direct), one per pair of cores
    (lockstep: controller and drive process per trial); at least one."""
    cores = available_cores() if cores is None else cores
    return max(1, cores if engine == "direct" else cores // 2)


@contextmanager
def dask_client(
    scheduler: str | None, workers: int | None, engine: Engine, *, dashboard: bool = True
) -> Iterator[Client]:
    """A client of the scheduler at ``scheduler``, or of a local cluster of ``workers``
    single-threaded processes (default :func:`default_workers`); closed on the way out."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as err:
            why = f"a reachable Dask scheduler ({err})"
            raise ConfigError("--scheduler", scheduler, why) from err
        try:
            yield client
        finally:
            client.close()
        return
    n = default_workers(engine) if workers is None else workers
    if n < 1:
        raise ConfigError("--workers", str(n), "at least 1 worker")
    import dask

    # the workers' statistical profiler samples every thread's stack every 10 ms: in a point's
    # pure-Python cycle loop that takes the GIL often enough to halve its speed
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0" if dashboard else None,
            silence_logs=logging.ERROR,
        )
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


class _SweepStop:
    """A worker's view of the sweep's stop event, asked at most every ``STOP_POLL_S``."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._next = 0.0
        self._set = False

    def is_set(self) -> bool:
        if self._set:
            return True
        now = time.monotonic()
        if now >= self._next:
            from distributed import Event

            self._next = now + STOP_POLL_S
            self._set = Event(self.name).is_set()
        return self._set


def _run_on_worker(task: PointTask, stop_name: str) -> PointOutcome:
    return run_point(task, _SweepStop(stop_name))


def _lost(task: PointTask, why: str) -> PointOutcome:
    return PointOutcome(task.index, task.key, task.engine, "error", why.splitlines()[0])


def run_tasks(
    client: Client,
    tasks: Sequence[PointTask],
    on_outcome: Callable[[PointOutcome], None],
) -> bool:
    """Run every task on ``client``'s cluster; ``on_outcome`` gets each outcome as it
    completes (in this thread). Returns False if a Ctrl-C stopped the sweep (the points in
    flight then ended at a cycle boundary and were handed over, the others were cancelled)."""
    from distributed import Event, as_completed

    if not tasks:
        return True
    run_id = uuid.uuid4().hex[:12]
    stop = Event(f"hil-sweep-stop-{run_id}", client=client)
    futures: dict[Future[PointOutcome], PointTask] = {
        client.submit(
            _run_on_worker, task, stop.name, key=f"hil-point-{run_id}-{task.index}", pure=False
        ): task
        for task in tasks
    }
    try:
        for future in as_completed(futures):
            on_outcome(_outcome(future, futures[future]))
    except KeyboardInterrupt:
        stop.set()
        _finish_running(client, futures, on_outcome)
        return False
    return True


def _outcome(future: Future[PointOutcome], task: PointTask) -> PointOutcome:
    """A finished future's outcome; a task that failed outside the point (its worker died,
    it could not be sent) becomes an error outcome too."""
    if future.status == "finished":
        outcome = future.result()
        assert isinstance(outcome, PointOutcome)
        return outcome
    if future.status == "cancelled":
        return _lost(task, "cancelled")
    error = future.exception()
    return _lost(task, f"task failed: {type(error).__name__}: {error}")


def _finish_running(
    client: Client,
    futures: dict[Future[PointOutcome], PointTask],
    on_outcome: Callable[[PointOutcome], None],
) -> None:
    """After a stop: cancel what has not started, wait for what runs to stop, hand it over."""
    from distributed import wait

    pending = [f for f in futures if not f.done()]
    try:
        processing = set(client.run_on_scheduler(_processing, keys=[f.key for f in pending]))
    except Exception:  # the scheduler is going: nothing to save
        processing = set()
    running = [f for f in pending if f.key in processing]
    for future in pending:
        if future.key not in processing:
            future.cancel()
    if running:
        wait(running, timeout=STOP_GRACE_S)
    for future in running:
        if future.done():
            on_outcome(_outcome(future, futures[future]))
        else:
            future.cancel()


def _processing(dask_scheduler: Any, keys: list[str]) -> list[str]:
    """Of ``keys``, the tasks running on a worker now (run on the scheduler)."""
    tasks = dask_scheduler.tasks
    return [k for k in keys if k in tasks and tasks[k].state == "processing"]
