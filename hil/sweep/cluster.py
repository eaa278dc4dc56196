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
import socket
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING

from hil.sweep.point import Engine, PointOutcome, PointTask, run_point
from kernel.errors import ConfigError

if TYPE_CHECKING:
    from distributed import Client, Future

__all__ = ["dask_client", "default_workers", "run_tasks"]

STOP_POLL_S = 0.2
"""[s] how often a running point asks the scheduler whether the sweep was stopped."""
QUIET: dict[str, object] = {
    # the workers' statistical profiler samples every thread's stack every 10 ms: in a point's
    # pure-Python cycle loop that takes the GIL often enough to halve its speed
    "distributed.worker.profile.enabled": False,
    # an idle local cluster's periodic work (the event-loop tick every 20 ms, the memory
    # monitor every 100 ms, the system monitor every 500 ms, work stealing every 100 ms) took
    # 12 % of a core here; a lockstep trial's two polling processes need both cores whole
    # (2 % with these)
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.scheduler.work-stealing": False,  # points are alike and fed two per worker
}
"""Dask configuration of a local sweep cluster."""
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
        _check_reachable(scheduler)
        try:
            client = Client(scheduler, timeout="10s")
        except Exception as err:  # unreachable, malformed, or not a Dask scheduler
            why = f"the address of a reachable Dask scheduler ({type(err).__name__}: {err})"
            raise ConfigError("--scheduler", scheduler, " ".join(why.split())) from err
        try:
            yield client
        finally:
            client.close()
        return
    n = default_workers(engine) if workers is None else workers
    if n < 1:
        raise ConfigError("--workers", str(n), "at least 1 worker")
    import dask

    with dask.config.set(QUIET):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0" if dashboard else None,
            silence_logs=logging.ERROR,
            preload=["hil.sweep.worker_setup"],  # the workers ignore a terminal's Ctrl-C
        )
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def _check_reachable(address: str) -> None:
    """A scheduler address is ``[tcp://]HOST:PORT`` with something listening there (checked
    before a client starts its event loop on it).

    :raises ConfigError: naming ``--scheduler``."""
    from distributed.comm.addressing import get_address_host_port, parse_address

    try:
        scheme, _ = parse_address(address)
        host, port = get_address_host_port(address)
    except ValueError as err:
        raise ConfigError("--scheduler", address, f"tcp://HOST:PORT ({err})") from err
    if scheme not in ("tcp", "tls"):
        return  # another transport: the client judges
    try:
        socket.create_connection((host, port), timeout=5.0).close()
    except OSError as err:
        why = f"a Dask scheduler listening at {host}:{port} ({err.strerror or err})"
        raise ConfigError("--scheduler", address, why) from err


class _SweepStop:
    """A worker's view of the sweep's stop event, asked at most every ``STOP_POLL_S``."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.reason = "sweep stopped"  # who asked, for the stopped trial's outcome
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
    stop = _SweepStop(stop_name)
    if stop.is_set():  # queued when the sweep was stopped: not run, not a row
        return PointOutcome(task.index, task.key, task.engine, "cancelled", "sweep stopped")
    return run_point(task, stop)


def _lost(task: PointTask, why: str) -> PointOutcome:
    return PointOutcome(task.index, task.key, task.engine, "error", why.splitlines()[0])


def _in_flight(client: Client) -> int:
    """Tasks to keep submitted: twice the workers' threads (each worker has one queued
    behind the one it runs), at least 4; the rest wait here, not on the scheduler."""
    try:
        workers = client.scheduler_info()["workers"].values()
        threads = int(sum(w.get("nthreads", 1) for w in workers))
    except Exception:  # an exotic scheduler: a moderate batch
        threads = 8
    return max(4, 2 * threads)


def run_tasks(
    client: Client,
    tasks: Sequence[PointTask],
    on_outcome: Callable[[PointOutcome], None],
) -> bool:
    """Run every task on ``client``'s cluster, a bounded number submitted at a time;
    ``on_outcome`` gets each outcome as it completes (in this thread; an exception it raises
    ends the sweep). Returns False if a Ctrl-C stopped the sweep: the points in flight ended
    at a cycle boundary and were handed over, the others were not run."""
    from distributed import Event, as_completed

    if not tasks:
        return True
    run_id = uuid.uuid4().hex[:12]
    stop = Event(f"hil-sweep-stop-{run_id}", client=client)
    waiting = iter(tasks)
    submitted: dict[Future[PointOutcome], PointTask] = {}
    reported: set[Future[PointOutcome]] = set()

    def submit() -> Future[PointOutcome] | None:
        task = next(waiting, None)
        if task is None:
            return None
        key = f"hil-point-{run_id}-{task.index}"
        future: Future[PointOutcome] = client.submit(
            _run_on_worker, task, stop.name, key=key, pure=False
        )
        submitted[future] = task
        return future

    first = [f for f in (submit() for _ in range(_in_flight(client))) if f is not None]
    completed = as_completed(first)
    try:
        for future in completed:
            reported.add(future)
            _hand_over(future, submitted[future], on_outcome)
            following = submit()
            if following is not None:
                completed.add(following)
    except KeyboardInterrupt:
        stop.set()
        _finish_running(client, submitted, reported, on_outcome)
        return False
    return True


def _hand_over(
    future: Future[PointOutcome], task: PointTask, on_outcome: Callable[[PointOutcome], None]
) -> None:
    outcome = _outcome(future, task)
    if outcome.status != "cancelled":
        on_outcome(outcome)


def _outcome(future: Future[PointOutcome], task: PointTask) -> PointOutcome:
    """A finished future's outcome; a task that failed outside the point (its worker died,
    it could not be sent) becomes an error outcome too."""
    if future.status == "finished":
        outcome = future.result()
        assert isinstance(outcome, PointOutcome)
        return outcome
    if future.status == "cancelled":
        return PointOutcome(task.index, task.key, task.engine, "cancelled", "cancelled")
    error = future.exception()
    return _lost(task, f"task failed: {type(error).__name__}: {error}")


def _finish_running(
    client: Client,
    submitted: dict[Future[PointOutcome], PointTask],
    reported: set[Future[PointOutcome]],
    on_outcome: Callable[[PointOutcome], None],
) -> None:
    """After a stop: hand over what finished but was not reported yet, wait for what runs to
    stop at a cycle boundary and hand it over; what had not started returns without running
    (it sees the stop as it starts) or is cancelled."""
    from distributed import wait

    unreported = [f for f in submitted if f not in reported]
    try:
        wait(unreported, timeout=STOP_GRACE_S)
    except TimeoutError:
        pass  # a point that does not stop in time is lost, the others are kept
    except Exception:  # the scheduler is gone: keep what arrived
        pass
    for future in unreported:
        if future.done():
            _hand_over(future, submitted[future], on_outcome)
        else:
            future.cancel()
