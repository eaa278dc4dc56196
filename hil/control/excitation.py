"""Excitation forces of identification, added to the control law as an extra term.

Each is an :class:`~hil.control.law.ExtraTerm` (its force is recorded as the cycle's
``u_extra``, so a trial with an excitation has no other extra term: no DOB) and says in which
time windows the feedback is to be off (:attr:`Excitation.open_windows`; none for an
excitation injected into a closed loop). Forces at the nut [N], times [s] from the trial's
start (the reference's t).

- :class:`ForceRamps` (002 5.2, break-away): from each start, a force ramp at ``rate`` N/s in
  the given direction up to ``level`` N, open loop; once the axis has moved ``stop_distance``
  from where the ramp began (gross sliding) the force is cut to 0 for the rest of the window,
  so that the axis stops within the stroke. The position is only watched to end the ramp
  (a safety stop, as on a real break-away test): the force itself is a function of time.
- :class:`PreslidingLoop` (002 5.3, appendix C; 001's virgin curve): open loop, a triangle
  force from 0 up to +amplitude (the virgin curve), down to -amplitude and back, ``cycles``
  times, ending at 0, at ``period`` s a cycle: below break-away, the presliding loop;
  optionally after a decaying alternating force that wipes out the friction's memory.
- :class:`Chirp` (002 4.2 and 6.3): a sine sweep from ``f_start`` to ``f_end`` Hz (``log`` or
  ``linear``), repeated every ``period`` s from ``start`` to ``end``, faded in over its first
  0.1 s; in a closed loop it is 002's w added to the controller output (``u_extra`` = w),
  with the feedback off over it (``open_loop``, or controller ``open-loop``) the presliding
  FRF's force.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from hil.reference.base import ReferenceSample
from kernel.errors import ConfigError
from kernel.params import check_keys, check_number, with_source

__all__ = ["EXCITATIONS", "Chirp", "Excitation", "ForceRamps", "PreslidingLoop", "build_excitation"]

EXCITATIONS = ("ramps", "presliding", "chirp")


class Excitation:
    """An additive force term with the windows [(start, end), s] in which feedback is off."""

    open_windows: tuple[tuple[float, float], ...] = ()
    free_travel: float = 0.0
    """[m] how far the excitation means the axis to move with the feedback off (0: not by
    design); the supervision's default following-error limit allows for it."""

    def force(self, t: float, position: float) -> float:
        """The force [N] at ``t`` [s] with the axis at ``position`` [m]."""
        raise NotImplementedError

    def step(
        self, ref: ReferenceSample, position: float, velocity: float, previous_command: float
    ) -> float:
        """The force [N] of this cycle (the :class:`~hil.control.law.ExtraTerm` protocol)."""
        return self.force(ref.t, position)

    def reset(self) -> None:
        """Return to the initial state."""
        return None


class ForceRamps(Excitation):
    """Break-away ramps (see the module docstring).

    :param starts: the ramps' start times [s], increasing.
    :param directions: +1 or -1 per ramp.
    :param rate: the ramp's slope [N/s] (> 0); ``level``: its top [N] (> 0);
    :param stop_distance: travel [m] from the ramp's start that ends it (> 0);
    :param window: how long each ramp's open-loop window lasts [s] (> level / rate).
    """

    def __init__(
        self, starts: Sequence[float], directions: Sequence[int], rate: float, level: float,
        stop_distance: float, window: float,
    ) -> None:  # fmt: skip
        owner = "ForceRamps"
        if len(starts) != len(directions) or not starts:
            raise ConfigError(owner, "directions", "one direction per start, at least one")
        self.rate = check_number(owner, "rate", rate, "N/s", above=0.0)
        self.level = check_number(owner, "level", level, "N", above=0.0)
        self.stop_distance = check_number(owner, "stop_distance", stop_distance, "m", above=0.0)
        self.free_travel = self.stop_distance
        self.window = check_number(owner, "window", window, "s", above=self.level / self.rate)
        self.starts = tuple(float(s) for s in starts)
        if any(b < a + self.window for a, b in zip(self.starts, self.starts[1:], strict=False)):
            raise ConfigError(owner, "starts", f"starts at least one window ({window:g} s) apart")
        for d in directions:
            if d not in (1, -1):
                raise ConfigError(owner, "directions", f"+1 or -1, got {d!r}")
        self.directions = tuple(int(d) for d in directions)
        self.open_windows = tuple((s, s + self.window) for s in self.starts)
        self.reset()

    def reset(self) -> None:
        self._index = -1
        self._origin = 0.0
        self._stopped = False

    def force(self, t: float, position: float) -> float:
        index = -1
        for i, (start, end) in enumerate(self.open_windows):
            if start <= t < end:
                index = i
                break
        if index < 0:
            return 0.0
        if index != self._index:
            self._index, self._origin, self._stopped = index, position, False
        if self._stopped or abs(position - self._origin) > self.stop_distance:
            self._stopped = True
            return 0.0
        return self.directions[index] * min(self.rate * (t - self.starts[index]), self.level)


def triangle(u: float) -> float:
    """The unit triangle wave of period 1 from 0 rising: 0, 1 at 1/4, -1 at 3/4, 0 at 1."""
    u -= math.floor(u)
    if u < 0.25:
        return 4.0 * u
    if u < 0.75:
        return 2.0 - 4.0 * u
    return 4.0 * u - 4.0


class PreslidingLoop(Excitation):
    """The presliding loop's triangle force: ``amplitude`` [N], ``period`` [s] a cycle,
    ``cycles`` cycles from :attr:`loop_start` [s]; open loop throughout.

    A loop's fits read its first branch as the virgin curve, from a friction without memory.
    An axis brought to rest by its controller is not in that state (its elements hold what
    the last motion and the settling left). ``wipe_cycles`` > 0 cycles of ``wipe_period``
    [s] from ``start`` first wipe the memory out: a triangle whose amplitude falls linearly
    from ``amplitude`` to 0 (each turn a smaller loop inside the last, as a decaying AC field
    demagnetises a hysteretic material), which leaves every element that slips within the
    amplitude within about one decrement (amplitude / wipe_cycles) of zero force (one that
    never slips keeps its preload: a spring, it only shifts the loop); the loop follows."""

    def __init__(
        self, amplitude: float, period: float, cycles: int, start: float = 0.0,
        wipe_cycles: int = 0, wipe_period: float = 0.25,
    ) -> None:  # fmt: skip
        owner = "PreslidingLoop"
        self.amplitude = check_number(owner, "amplitude", amplitude, "N", above=0.0)
        self.period = check_number(owner, "period", period, "s", above=0.0)
        if isinstance(cycles, bool) or not isinstance(cycles, int) or cycles < 1:
            raise ConfigError(owner, "cycles", f"an integer >= 1, got {cycles!r}")
        if isinstance(wipe_cycles, bool) or not isinstance(wipe_cycles, int) or wipe_cycles < 0:
            raise ConfigError(owner, "wipe_cycles", f"an integer >= 0, got {wipe_cycles!r}")
        self.cycles = cycles
        self.wipe_cycles = wipe_cycles
        self.wipe_period = check_number(owner, "wipe_period", wipe_period, "s", above=0.0)
        self.start = check_number(owner, "start", start, "s", at_least=0.0)
        self.loop_start = self.start + wipe_cycles * self.wipe_period
        self.end = self.loop_start + cycles * self.period
        self.open_windows = ((self.start, self.end),)

    def force(self, t: float, position: float) -> float:
        if not self.start <= t < self.end:
            return 0.0
        if t < self.loop_start:
            tau = t - self.start
            fading = 1.0 - tau / (self.loop_start - self.start)
            return self.amplitude * fading * triangle(tau / self.wipe_period)
        return self.amplitude * triangle((t - self.loop_start) / self.period)


class Chirp(Excitation):
    """A repeated sine sweep (see the module docstring); ``open_loop`` gives the feedback's
    off-window over the whole sweep (for a trial whose controller is not ``open-loop``)."""

    FADE = 0.1
    """s: the amplitude's raised-cosine fade-in."""

    def __init__(
        self, amplitude: float, f_start: float, f_end: float, period: float, start: float,
        end: float, shape: str = "log", open_loop: bool = False,
    ) -> None:  # fmt: skip
        owner = "Chirp"
        self.amplitude = check_number(owner, "amplitude", amplitude, "N", above=0.0)
        self.f_start = check_number(owner, "f_start", f_start, "Hz", above=0.0)
        self.f_end = check_number(owner, "f_end", f_end, "Hz", above=self.f_start)
        self.period = check_number(owner, "period", period, "s", above=0.0)
        self.start = check_number(owner, "start", start, "s", at_least=0.0)
        self.end = check_number(owner, "end", end, "s", above=self.start)
        if shape not in ("log", "linear"):
            raise ConfigError(owner, "shape", f"'log' or 'linear', got {shape!r}")
        self.shape = shape
        self.open_windows = ((self.start, self.end),) if open_loop else ()

    def phase(self, tau: float) -> float:
        """The sweep's phase [rad] at ``tau`` [s] into a period."""
        f0, f1, p = self.f_start, self.f_end, self.period
        if self.shape == "linear":
            return 2.0 * math.pi * (f0 * tau + 0.5 * (f1 - f0) / p * tau * tau)
        ratio = math.log(f1 / f0)
        return 2.0 * math.pi * f0 * p / ratio * (math.exp(ratio * tau / p) - 1.0)

    def force(self, t: float, position: float) -> float:
        if not self.start <= t < self.end:
            return 0.0
        tau = t - self.start
        fade = 1.0 if tau >= self.FADE else 0.5 * (1.0 - math.cos(math.pi * tau / self.FADE))
        return fade * self.amplitude * math.sin(self.phase(math.fmod(tau, self.period)))


def _float(source: str, params: Mapping[str, object], key: str, default: float | None) -> float:
    if key not in params:
        if default is None:
            raise ConfigError(source, key, "a number (required)")
        return default
    return check_number(source, key, params[key], "")


def build_excitation(kind: str, params: Mapping[str, object], source: str) -> Excitation:
    """The excitation of an ``[excitation]`` table: ``kind`` and its keys (SI).

    ======== ==================================================== ===========================
    kind     required                                             optional (default)
    ======== ==================================================== ===========================
    ramps    starts [s], directions (+1/-1), level [N]            rate (10 N/s),
                                                                  stop_distance (1e-3 m),
                                                                  window (level / rate + 2 s)
    presl.   amplitude [N], period [s], cycles                    start (0 s), wipe_cycles
                                                                  (0), wipe_period (0.25 s)
    chirp    amplitude [N], f_start, f_end [Hz], period, start,   shape ("log"), open_loop
             end [s]                                              (false)
    ======== ==================================================== ===========================
    """
    try:
        if kind == "ramps":
            optional = ("rate", "stop_distance", "window")
            check_keys(source, kind, params, ("starts", "directions", "level"), optional)
            starts, directions = params["starts"], params["directions"]
            if not isinstance(starts, list | tuple) or not isinstance(directions, list | tuple):
                raise ConfigError(source, "starts", "lists of start times and directions")
            level = _float(source, params, "level", None)
            rate = _float(source, params, "rate", 10.0)
            return ForceRamps(
                [check_number(source, "starts", s, "s") for s in starts],
                [d if isinstance(d, int) else 0 for d in directions],
                rate, level, _float(source, params, "stop_distance", 1e-3),
                _float(source, params, "window", level / rate + 2.0),
            )  # fmt: skip
        if kind == "presliding":
            optional = ("start", "wipe_cycles", "wipe_period")
            check_keys(source, kind, params, ("amplitude", "period", "cycles"), optional)
            cycles, wipe = params["cycles"], params.get("wipe_cycles", 0)
            return PreslidingLoop(
                _float(source, params, "amplitude", None), _float(source, params, "period", None),
                cycles if isinstance(cycles, int) else 0, _float(source, params, "start", 0.0),
                wipe if isinstance(wipe, int) else -1, _float(source, params, "wipe_period", 0.25),
            )  # fmt: skip
        if kind == "chirp":
            required = ("amplitude", "f_start", "f_end", "period", "start", "end")
            check_keys(source, kind, params, required, ("shape", "open_loop"))
            shape, open_loop = params.get("shape", "log"), params.get("open_loop", False)
            if not isinstance(open_loop, bool):
                raise ConfigError(source, "open_loop", f"true or false, got {open_loop!r}")
            a, f0, f1, period, start, end = (_float(source, params, k, None) for k in required)
            return Chirp(a, f0, f1, period, start, end, shape=str(shape), open_loop=open_loop)
    except ConfigError as err:
        if err.source in ("ForceRamps", "PreslidingLoop", "Chirp"):
            raise with_source(err, source) from err
        raise
    raise ConfigError(source, "kind", f"one of {', '.join(EXCITATIONS)}, got {kind!r}")
