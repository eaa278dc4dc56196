"""Feedback design from the nominal plant: a PID for a closed-loop bandwidth.

000 gives its feedback only as "a PID compensator ... the resulting bandwidth of the closed loop
is 20 Hz" (section 2.2). The rule here: place the closed-loop poles of the rigid body m x'' +
b x' = u (:class:`~hil.control.rigid_body.RigidBody`) under C(s) = kp + ki / s + kd s at

    m (s + w) (s^2 + 2 zeta w s + w^2)      =>  kd = (2 zeta + 1) m w - b,
                                                kp = (2 zeta + 1) m w^2,  ki = m w^3

(zeta = 0.7 by default), and choose w so that the closed loop T = C P / (1 + C P) of the
discrete controller as the bench runs it (:class:`~hil.control.pid.PID`: Tustin, the
derivative through its first-order filter) and the zero-order-hold plant at the control
period first falls to -3 dB at the wanted frequency (:func:`closed_loop_bandwidth`). The
controller's zeros lift T above the poles' w, so w ends below the bandwidth.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hil.control.pid import PID
from hil.control.rigid_body import RigidBody
from kernel.errors import ConfigError
from kernel.params import check_number

_OWNER = "pid_for_bandwidth"
HALF_POWER = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class PidGains:
    """kp [N/m], ki [N/(m s)], kd [N s/m], the derivative filter [Hz], and the pole
    frequency w [rad/s] they were placed with."""

    kp: float
    ki: float
    kd: float
    derivative_filter_hz: float
    pole_rad_per_s: float

    def controller(self, h: float, integral_limit: float = math.inf) -> PID:
        return PID(self.kp, self.ki, self.kd, self.derivative_filter_hz, integral_limit, h=h)


def _response(pid: PID, plant: RigidBody) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """|T(f)| of the discrete PID and the ZOH plant, f [Hz] an array."""
    num, den = pid.discrete_tf()
    (a11, a12), (_, a22) = plant.zoh(pid.h)[0]
    b1, b2 = plant.zoh(pid.h)[1]

    def magnitude(frequency: NDArray[np.float64]) -> NDArray[np.float64]:
        z = np.exp(2j * np.pi * frequency * pid.h)
        plant_z = (b1 * (z - a22) + a12 * b2) / ((z - a11) * (z - a22))
        loop = np.polyval(num, z) / np.polyval(den, z) * plant_z
        return np.asarray(np.abs(loop / (1.0 + loop)), dtype=np.float64)

    return magnitude


def closed_loop_gain(
    pid: PID, plant: RigidBody, frequency: NDArray[np.float64]
) -> NDArray[np.float64]:
    """|T| = |C P / (1 + C P)| at ``frequency`` [Hz], the discrete PID and the ZOH plant."""
    return _response(pid, plant)(np.asarray(frequency, dtype=np.float64))


def closed_loop_bandwidth(pid: PID, plant: RigidBody, points: int = 800) -> float:
    """The lowest frequency [Hz] at which |T| falls below -3 dB (log-spaced search from
    0.01 Hz to Nyquist, then refined on a fine grid between the two points around it); NaN
    if it never does."""
    magnitude = _response(pid, plant)
    grid = np.geomspace(0.01, 0.5 / pid.h * 0.999, points)
    below = np.nonzero(magnitude(grid) < HALF_POWER)[0]
    if below.size == 0:
        return math.nan
    first = int(below[0])
    low, high = float(grid[max(first - 1, 0)]), float(grid[first])
    for _ in range(3):  # each pass narrows the interval 1000-fold
        fine = np.linspace(low, high, 1001)
        at = int(np.nonzero(magnitude(fine) < HALF_POWER)[0][0])
        low, high = float(fine[max(at - 1, 0)]), float(fine[at])
    return 0.5 * (low + high)


def closed_loop_poles(pid: PID, plant: RigidBody) -> NDArray[np.complex128]:
    """The poles (z) of the discrete closed loop: the roots of den_C den_P + num_C num_P."""
    num, den = pid.discrete_tf()
    (a11, a12), (_, a22) = plant.zoh(pid.h)[0]
    b1, b2 = plant.zoh(pid.h)[1]
    plant_num = np.array([b1, a12 * b2 - b1 * a22])
    plant_den = np.poly([a11, a22])
    characteristic = np.polyadd(np.polymul(den, plant_den), np.polymul(num, plant_num))
    return np.asarray(np.roots(characteristic), dtype=np.complex128)


def is_stable(pid: PID, plant: RigidBody) -> bool:
    """Every closed-loop pole strictly inside the unit circle."""
    return bool(np.all(np.abs(closed_loop_poles(pid, plant)) < 1.0))


def _gains(plant: RigidBody, w: float, zeta: float, filter_hz: float) -> PidGains:
    m, b = plant.mass, plant.viscous
    kd = (2.0 * zeta + 1.0) * m * w - b
    return PidGains((2.0 * zeta + 1.0) * m * w * w, m * w**3, max(kd, 0.0), filter_hz, w)


@functools.lru_cache(maxsize=64)
def pid_for_bandwidth(
    plant: RigidBody,
    bandwidth_hz: float,
    h: float,
    *,
    zeta: float = 0.7,
    derivative_filter_hz: float | None = None,
) -> PidGains:
    """The PID (module docstring) whose discrete closed loop on ``plant`` has its -3 dB
    bandwidth at ``bandwidth_hz`` [Hz] with the control period ``h`` [s]; the derivative
    filter at ``derivative_filter_hz`` (default 10 bandwidths, at most 0.4 / h).

    Designs are cached (the same plant, bandwidth and period give the same gains: a sweep
    designs once per distinct point, not per check and run).

    :raises ConfigError: a bandwidth no w reaches (too close to Nyquist for the filter), or a
        design whose discrete closed loop is unstable (a derivative filter too low)."""
    check_number(_OWNER, "bandwidth_hz", bandwidth_hz, "Hz", above=0.0, below=0.25 / h)
    check_number(_OWNER, "zeta", zeta, "", above=0.0)
    filter_hz = derivative_filter_hz
    if filter_hz is None:
        filter_hz = min(10.0 * bandwidth_hz, 0.4 / h)

    def bandwidth(w: float) -> float:
        return closed_loop_bandwidth(_gains(plant, w, zeta, filter_hz).controller(h), plant)

    low, high = 2.0 * math.pi * bandwidth_hz / 20.0, 2.0 * math.pi * bandwidth_hz
    if not bandwidth(low) < bandwidth_hz < bandwidth(high):
        raise ConfigError(
            _OWNER, "bandwidth_hz", f"a bandwidth a PID reaches at h = {h:g} s, got {bandwidth_hz}"
        )
    for _ in range(40):  # the ratio high / low = 20 ** (2 ** -40): far below the 0.1 % asked
        mid = math.sqrt(low * high)
        if bandwidth(mid) < bandwidth_hz:
            low = mid
        else:
            high = mid
    gains = _gains(plant, math.sqrt(low * high), zeta, filter_hz)
    if not is_stable(gains.controller(h), plant):
        raise ConfigError(
            _OWNER,
            "derivative_filter_hz",
            f"a design whose closed loop is stable: {filter_hz:g} Hz with damping {zeta:g} "
            f"leaves a pole outside the unit circle at {bandwidth_hz:g} Hz (a filter well "
            f"above the bandwidth, e.g. the default {min(10 * bandwidth_hz, 0.4 / h):g} Hz)",
        )
    return gains
