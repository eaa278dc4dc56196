"""What Linux offers a realtime cycle loop without root, asked for and reported: the calling
thread on one CPU (``sched_setaffinity``), ``SCHED_FIFO`` (``sched_setscheduler``: refused
without ``CAP_SYS_NICE`` or an ``RLIMIT_RTPRIO``), every page locked in memory (``mlockall``
with ``MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT``: refused beyond ``RLIMIT_MEMLOCK``), the
garbage collector run once, frozen and off. Whatever is refused is left as it was and said so;
everything is undone on leaving :func:`realtime_host`.

``SCHED_FIFO`` is asked for only where the loop leaves the kernel's real-time budget room
(``/proc/sys/kernel/sched_rt_runtime_us`` of every ``sched_rt_period_us``, by default 950 000
of 1 000 000 µs; -1: unthrottled), unless asked explicitly: the loop spin-waits (the last
:data:`hil.link.mode.SPIN` of each wait, and about as long again after the frames, as
``udp_loopback`` polls), so above a hundred hertz or so it takes its CPU nearly all the time,
and a throttled kernel stops a real-time thread that does for the rest of each second: a stall
of some 50 ms, which the pre-flight measures and refuses. Asked for when the spinning
(``rate x 2 SPIN``) is at most :data:`FIFO_BUDGET_SHARE` of the budget.

Affinity and the scheduler are the calling thread's (Linux applies them per thread): the
recorder's threads, started before, keep theirs. A process started inside would inherit both
(and ``SCHED_FIFO`` on the loop's CPU would starve it): start the emulated drive first.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import gc
import os
import resource
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from typing import Final

from hil.link.mode import SPIN

__all__ = [
    "FIFO_PRIORITY",
    "HostSetup",
    "fifo_fits",
    "realtime_host",
    "rt_throttle",
    "scheduled",
]

FIFO_PRIORITY: Final = 40
"""The ``SCHED_FIFO`` priority asked for (at most what ``RLIMIT_RTPRIO`` allows): below the
kernel's threaded interrupt handlers (50), which deliver the frames the loop waits for."""
FIFO_BUDGET_SHARE: Final = 0.5
"""The share of the kernel's real-time budget the loop's spinning may take under ``SCHED_FIFO``."""
MCL_CURRENT: Final = 1
MCL_FUTURE: Final = 2
MCL_ONFAULT: Final = 4
"""``mlockall`` flags (Linux, <sys/mman.h>). ``MCL_ONFAULT`` (Linux 4.4): lock the pages
resident now and each page as it is first touched, instead of faulting in everything mapped:
a Python process maps several times what it uses (thread stacks, arenas, libraries), and
populating it all would grow its memory by that much for good (``munlockall`` unlocks, it
does not give the pages back). Without it (older kernels: ``EINVAL``) the lock populates."""
MEMLOCK_HEADROOM: Final = 2.0
"""With a finite ``RLIMIT_MEMLOCK`` (and no root), memory is locked only when the limit is at
least this many times what the process maps: with ``MCL_FUTURE`` an allocation beyond the limit
fails, so a limit just above today's size would turn the trial's growth into MemoryError."""


@dataclass(frozen=True)
class HostSetup:
    """What the loop got, one phrase each: ``cpu`` (affinity), ``scheduler``, ``memory``
    (locking), ``gc``; and whether each was granted."""

    cpu: str
    scheduler: str
    memory: str
    gc: str
    pinned: bool = False
    fifo: bool = False
    locked: bool = False

    def line(self) -> str:
        """One line for the log: ``realtime host: CPU 1 of 0-1; SCHED_FIFO refused (...); ...``."""
        return f"realtime host: {self.cpu}; {self.scheduler}; {self.memory}; {self.gc}"

    def metadata(self) -> dict[str, str]:
        """The host part of the recording's ``"realtime"`` metadata record."""
        return {
            "host_cpu": self.cpu,
            "host_scheduler": self.scheduler,
            "host_memory": self.memory,
            "host_gc": self.gc,
        }


def _cpus(cpus: set[int]) -> str:
    """``0-1``, ``0,2,5``: a CPU set as Linux lists write it."""
    ordered = sorted(cpus)
    if ordered == list(range(ordered[0], ordered[-1] + 1)) and len(ordered) > 1:
        return f"{ordered[0]}-{ordered[-1]}"
    return ",".join(str(c) for c in ordered)


def _limit(value: int) -> str:
    return "unlimited" if value == resource.RLIM_INFINITY else str(value)


def _size(n_bytes: int) -> str:
    if n_bytes == resource.RLIM_INFINITY:
        return "unlimited"
    return f"{n_bytes / 2**20:.0f} MiB" if n_bytes >= 2**20 else f"{n_bytes / 2**10:.0f} KiB"


def _pin(stack: ExitStack) -> tuple[bool, str]:
    """The calling thread on the last CPU it may use (the first ones take most interrupts)."""
    allowed = os.sched_getaffinity(0)
    if len(allowed) < 2:
        return False, f"CPU {_cpus(allowed)} (the only one allowed)"
    cpu = max(allowed)
    try:
        os.sched_setaffinity(0, {cpu})
    except OSError as err:
        return False, f"CPU affinity refused ({err.strerror})"
    stack.callback(os.sched_setaffinity, 0, allowed)
    return True, f"CPU {cpu} of {_cpus(allowed)}"


RT_RUNTIME: Final = "/proc/sys/kernel/sched_rt_runtime_us"
RT_PERIOD: Final = "/proc/sys/kernel/sched_rt_period_us"


def rt_throttle() -> tuple[int, int] | None:
    """The kernel's real-time budget: (runtime, period) [µs], None when unthrottled (or not
    Linux)."""
    try:
        with open(RT_RUNTIME, encoding="utf-8") as f:
            runtime = int(f.read())
        with open(RT_PERIOD, encoding="utf-8") as f:
            period = int(f.read())
    except (OSError, ValueError):
        return None
    return None if runtime < 0 else (runtime, period)


def fifo_fits(rate: float, throttle: tuple[int, int] | None) -> bool:
    """Whether a loop at ``rate`` [Hz] spinning ``2 SPIN`` a period stays within
    :data:`FIFO_BUDGET_SHARE` of the real-time budget ``throttle`` (None: unthrottled)."""
    if throttle is None:
        return True
    runtime, period = throttle
    return rate * 2.0 * SPIN <= FIFO_BUDGET_SHARE * runtime / period


def scheduled(stack: ExitStack, rate: float, ask: bool | None = None) -> tuple[bool, str]:
    """``SCHED_FIFO`` at :data:`FIFO_PRIORITY` or what ``RLIMIT_RTPRIO`` allows for the
    calling thread until ``stack`` closes, and what it got; the kernel is asked even when the
    limit says no (it knows the capabilities). ``ask`` None: where a loop at ``rate`` [Hz]
    fits the real-time budget (see the module)."""
    throttle = rt_throttle()
    if ask is None and not fifo_fits(rate, throttle):
        runtime, period = throttle or (0, 0)
        return False, (
            f"SCHED_FIFO not asked (the kernel gives real-time threads {runtime} of every "
            f"{period} µs: spinning at {rate:g} Hz would exhaust it and stall): normal scheduling"
        )
    if ask is False:
        return False, "SCHED_FIFO not asked: normal scheduling"
    allowed = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    unlimited = allowed == resource.RLIM_INFINITY or os.geteuid() == 0
    priority = FIFO_PRIORITY if unlimited else max(1, min(FIFO_PRIORITY, allowed))
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as err:
        return False, (
            f"SCHED_FIFO refused ({err.strerror}; RLIMIT_RTPRIO {_limit(allowed)}, "
            "no CAP_SYS_NICE): normal scheduling"
        )
    stack.callback(os.sched_setscheduler, 0, policy, param)
    return True, f"SCHED_FIFO priority {priority}"


def _mapped_bytes() -> int:
    """What the process maps (``VmSize``), bytes: what ``MCL_CURRENT`` would lock."""
    with open("/proc/self/status", encoding="utf-8") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


def _lock(stack: ExitStack) -> tuple[bool, str]:
    """Every page of the process locked now and from now on, where the limit leaves room; the
    kernel is asked unless it would grant a lock that leaves no room to grow."""
    limit = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0]
    mapped = _mapped_bytes()
    limits = f"RLIMIT_MEMLOCK {_size(limit)}, the process maps {_size(mapped)}"
    finite = limit != resource.RLIM_INFINITY and os.geteuid() != 0
    if finite and mapped <= limit < MEMLOCK_HEADROOM * mapped:
        return False, f"memory lock not asked ({limits}: no room to grow): pages may be swapped"
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    how = "as touched"
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) != 0:
        how = "all of it"
        if ctypes.get_errno() != errno.EINVAL or libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            code = ctypes.get_errno()
            return False, (
                f"memory lock refused ({os.strerror(code)}; {limits}): pages may be swapped"
            )
    stack.callback(libc.munlockall)
    return True, f"memory locked {how} ({limits})"


def _gc_off(stack: ExitStack) -> str:
    """One collection now, the survivors frozen (no later pass walks them), then none."""
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    stack.callback(gc.unfreeze)
    if was_enabled:
        stack.callback(gc.enable)
    return f"gc collected, {gc.get_freeze_count()} objects frozen, off"


@contextmanager
def realtime_host(
    rate: float, *, pin: bool = True, fifo: bool | None = None
) -> Iterator[HostSetup]:
    """Inside: the calling thread as real time as this host allows for a loop at ``rate``
    [Hz] (see the module); the :class:`HostSetup` says what it got. ``fifo``: ask for
    ``SCHED_FIFO`` (None: where it fits the kernel's real-time budget). Everything granted is
    undone on leaving."""
    with ExitStack() as stack:
        pinned, cpu = _pin(stack) if pin else (False, "CPU affinity not asked")
        got_fifo, scheduler = scheduled(stack, rate, fifo)
        locked, memory = _lock(stack)
        collector = _gc_off(stack)
        yield HostSetup(cpu, scheduler, memory, collector, pinned, got_fifo, locked)
