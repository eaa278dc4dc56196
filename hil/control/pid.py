"""PD and PID with a first-order derivative filter, discretized by (prewarped) Tustin.

    C_PD(s)  = kp + kd s w_f / (s + w_f)                 w_f = 2 pi derivative_filter_hz
    C_PID(s) = kp + ki / s + kd s w_f / (s + w_f)

e [m] -> force [N] with kp [N/m], ki [N/(m s)], kd [N s/m]. Every part is discretized with the
same (prewarped) Tustin map, so the sum equals the Tustin discretization of C(s) (what
:meth:`discrete_tf` returns and what the tests compare with :func:`scipy.signal.dlsim`).

With a measured velocity error de = v_ref - v_measured [m/s], the derivative part is
kd w_f / (s + w_f) applied to de instead of kd s w_f / (s + w_f) applied to e (the same
continuous law when de = de/dt). The two paths keep separate filter states: choose one per run.

Anti-windup (PID): the Tustin integrator I_k = I_(k-1) + ki (h'/2) (e_k + e_(k-1)) is clamped to
|I| <= integral_limit [N] every cycle (clamping), so it unwinds as soon as e changes sign.
"""

from __future__ import annotations

import math

from hil.control.base import FeedbackController, TransferFunction
from hil.control.lti import (
    ClampedIntegrator,
    DiscreteLTI,
    check_frequency,
    check_sample_time,
    tustin,
    tustin_sample_time,
)
from kernel.params import check_number


class PD(FeedbackController):
    """C(s) = kp + kd s w_f / (s + w_f), w_f = 2 pi ``derivative_filter_hz``.

    :param kp: proportional gain [N/m] (> 0).
    :param kd: derivative gain [N s/m] (>= 0).
    :param derivative_filter_hz: corner of the derivative's low-pass [Hz], 0 < f < 1 / (2 h).
    :param h: sample time [s] (> 0).
    :param prewarp_hz: Tustin prewarping frequency [Hz] (0 < f < 1 / (2 h)), or None.
    """

    uses_velocity_error = True
    _owner = "PD"

    def __init__(
        self,
        kp: float,
        kd: float,
        derivative_filter_hz: float,
        *,
        h: float,
        prewarp_hz: float | None = None,
    ) -> None:
        owner = self._owner
        self.h = check_sample_time(owner, h)
        self.kp = check_number(owner, "kp", kp, "N/m", above=0.0)
        self.kd = check_number(owner, "kd", kd, "N s/m", at_least=0.0)
        self.derivative_filter_hz = check_frequency(
            owner, "derivative_filter_hz", derivative_filter_hz, self.h
        )
        self.prewarp_hz = (
            None if prewarp_hz is None else check_frequency(owner, "prewarp_hz", prewarp_hz, self.h)
        )
        wf = 2.0 * math.pi * self.derivative_filter_hz
        self._wf = wf
        self._h_eff = tustin_sample_time(self.h, self.prewarp_hz)
        self._d_error = DiscreteLTI([self.kd * wf, 0.0], [1.0, wf], self.h, self.prewarp_hz)
        self._d_velocity = DiscreteLTI([self.kd * wf], [1.0, wf], self.h, self.prewarp_hz)

    def _derivative(self, error: float, velocity_error: float | None) -> float:
        if velocity_error is None:
            return self._d_error.step(error)
        return self._d_velocity.step(velocity_error)

    def step(self, error: float, velocity_error: float | None = None) -> float:
        """Position error [m] (velocity error [m/s] if measured) -> force [N]."""
        return self.kp * error + self._derivative(error, velocity_error)

    def reset(self) -> None:
        self._d_error.reset()
        self._d_velocity.reset()

    def state(self) -> tuple[float, ...]:
        """(derivative filter state on e [N], on the velocity error [N])."""
        return self._d_error.state() + self._d_velocity.state()

    def continuous_tf(self) -> TransferFunction:
        kp, kd, wf = self.kp, self.kd, self._wf
        return (kp + kd * wf, kp * wf), (1.0, wf)

    def discrete_tf(self) -> TransferFunction:
        num, den = self.continuous_tf()
        return tustin(num, den, self.h, self.prewarp_hz)


class PID(PD):
    """C(s) = kp + ki / s + kd s w_f / (s + w_f), with a clamped integrator.

    :param kp: proportional gain [N/m] (> 0).
    :param ki: integral gain [N/(m s)] (>= 0).
    :param kd: derivative gain [N s/m] (>= 0).
    :param derivative_filter_hz: corner of the derivative's low-pass [Hz], 0 < f < 1 / (2 h).
    :param integral_limit: clamp of the integral term [N] (> 0, may be inf).
    :param h: sample time [s] (> 0).
    :param prewarp_hz: Tustin prewarping frequency [Hz] (0 < f < 1 / (2 h)), or None.
    """

    _owner = "PID"

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        derivative_filter_hz: float,
        integral_limit: float = math.inf,
        *,
        h: float,
        prewarp_hz: float | None = None,
    ) -> None:
        super().__init__(kp, kd, derivative_filter_hz, h=h, prewarp_hz=prewarp_hz)
        self.ki = check_number("PID", "ki", ki, "N/(m s)", at_least=0.0)
        self.integral_limit = check_number(
            "PID", "integral_limit", integral_limit, "N", above=0.0, allow_inf=True
        )
        self._integrator = ClampedIntegrator(0.5 * self.ki * self._h_eff, self.integral_limit)

    @property
    def integral(self) -> float:
        """The integral term [N] of the last step (within +/- integral_limit)."""
        return self._integrator.value

    def step(self, error: float, velocity_error: float | None = None) -> float:
        """Position error [m] (velocity error [m/s] if measured) -> force [N]."""
        i = self._integrator.step(error)
        return self.kp * error + i + self._derivative(error, velocity_error)

    def reset(self) -> None:
        super().reset()
        self._integrator.reset()

    def state(self) -> tuple[float, ...]:
        """(integral term [N], derivative filter states [N])."""
        return (self._integrator.value, *super().state())

    def continuous_tf(self) -> TransferFunction:
        kp, ki, kd, wf = self.kp, self.ki, self.kd, self._wf
        return (kp + kd * wf, kp * wf + ki, ki * wf), (1.0, wf, 0.0)
