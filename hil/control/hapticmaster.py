"""The HapticMaster z-axis feedback controller (002 section 4.3, eq. 4.3 and Table 4.1).

    C(s) = k (s / w_z + 1) / (s / w_p + 1) * (s + w_i) / s,   w_x = 2 pi f_x

a lead filter (zero f_zero, pole f_pole) with gain k, times a PI factor 1 + w_i / s
(integral=True, 002's "PID"); without the PI factor (integral=False) it is 002's "PD", the lead
filter and gain alone. 002 Table 4.1: k = 50, f_zero = 8 Hz, f_pole = 500 Hz, f_int = 5 Hz,
bandwidth about 45 Hz, at 2500 Hz.

Units. Here e [m] -> force [N] and k is in N/m. 002's k = 50 (and its inertia gain
k_a = 0.0035) are in the units of its software output, which reaches the nut through the
amplifier gain, the motor constant and the screw, k_amp k_m 2 pi / p, a factor the report does
not print. The inertia feedforward pins it down: k_a times that factor is the moving mass,
m = 22 kg (002 eq. 4.5), so the factor is m / k_a = 6286 N per unit and 002's gain is
k = 50 * 22 / 0.0035 = 3.14e5 N/m (:data:`HAPTICMASTER_K`). With that k and the 22 kg double
integrator the loop crosses over at about 45 Hz, which is the bandwidth 002 reports.

Derivative from the tacho. 002's controller does not differentiate the position error: "the
derivative feedback is ... realised by using the tachometer" (002 section 4.1). With
``derivative="tacho"`` the lead is split into its proportional and derivative parts,

    k (s/w_z + 1)/(s/w_p + 1) = k + k (1/w_z - 1/w_p) s / (s/w_p + 1)

and s e is the measured velocity error v_r - v_m (tacho), low-passed at f_pole: the same C(s)
for an ideal tacho, without the encoder's quantization steps (5.08 um, i.e. k f_pole / f_zero
times that = 100 N a count through the differentiating lead) in the command. With
``derivative="position"`` the lead filters e itself.

Discretization: the lead filter k (s/w_z + 1)/(s/w_p + 1) (or the derivative part's low-pass)
is a :class:`DiscreteLTI` (Tustin, optionally prewarped); its output y [N] feeds the Tustin
integrator of w_i y (same map), clamped to +/- integral_limit [N] (anti-windup by clamping);
u = y + I.
"""

from __future__ import annotations

import math

import numpy as np

from hil.control.base import FeedbackController, TransferFunction
from hil.control.lti import (
    ClampedIntegrator,
    DiscreteLTI,
    check_frequency,
    check_sample_time,
    tustin_sample_time,
)
from kernel.errors import ModelError
from kernel.params import check_number

DOCUMENT_K = 50.0
"""002 Table 4.1 gain k, in 002's software units (not N/m)."""
DOCUMENT_KA = 0.0035
"""002 Table 4.1 inertia feedforward gain k_a, in 002's software units per m/s^2."""
HAPTICMASTER_MASS = 22.0
"""002 eq. 4.5: lumped moving mass of the z axis [kg] (motor 12.33 kg reflected + ~10 kg)."""
HAPTICMASTER_K = DOCUMENT_K * HAPTICMASTER_MASS / DOCUMENT_KA
"""002's k converted to N/m with the factor m / k_a (see the module docstring): 3.14e5 N/m."""
HAPTICMASTER_RATE_HZ = 2500.0
"""002's control loop rate [Hz]."""

_OWNER = "HapticMasterController"


class HapticMasterController(FeedbackController):
    """002's lead + integral controller, position error [m] -> force [N].

    :param k: gain [N/m] (> 0); 002's k = 50 is in its amplifier/loop units, ~
        :data:`HAPTICMASTER_K` = 3.14e5 N/m in SI (see the module docstring).
    :param f_zero: lead zero [Hz] (0 < f < 1 / (2 h)), 002: 8 Hz.
    :param f_pole: lead pole [Hz] (0 < f < 1 / (2 h)), 002: 500 Hz.
    :param f_int: integral corner [Hz] (0 < f < 1 / (2 h)), 002: 5 Hz; unused without integral.
    :param h: sample time [s] (> 0), 002: 1/2500 s.
    :param integral: True for 002's "PID" (with (s + w_i)/s), False for its "PD".
    :param integral_limit: clamp of the integral term [N] (> 0, may be inf).
    :param prewarp_hz: Tustin prewarping frequency [Hz], or None for plain Tustin.
    :param derivative: "position" (the lead filters e; ``velocity_error`` must not be passed)
        or "tacho" (the lead's derivative part acts on ``velocity_error``, which is required).
    """

    DERIVATIVES = ("position", "tacho")

    def __init__(
        self,
        k: float,
        f_zero: float = 8.0,
        f_pole: float = 500.0,
        f_int: float = 5.0,
        *,
        h: float,
        integral: bool = True,
        integral_limit: float = math.inf,
        prewarp_hz: float | None = None,
        derivative: str = "position",
    ) -> None:
        self.h = check_sample_time(_OWNER, h)
        if derivative not in self.DERIVATIVES:
            raise ModelError(
                f"{_OWNER}: derivative must be one of {', '.join(self.DERIVATIVES)}, "
                f"got {derivative!r}"
            )
        self.derivative = derivative
        self.uses_velocity_error = derivative == "tacho"
        self.k = check_number(_OWNER, "k", k, "N/m", above=0.0)
        self.f_zero = check_frequency(_OWNER, "f_zero", f_zero, self.h)
        self.f_pole = check_frequency(_OWNER, "f_pole", f_pole, self.h)
        self.integral = bool(integral)
        self.f_int = check_frequency(_OWNER, "f_int", f_int, self.h) if self.integral else f_int
        self.integral_limit = check_number(
            _OWNER, "integral_limit", integral_limit, "N", above=0.0, allow_inf=True
        )
        self.prewarp_hz = (
            None
            if prewarp_hz is None
            else check_frequency(_OWNER, "prewarp_hz", prewarp_hz, self.h)
        )
        wz = 2.0 * math.pi * self.f_zero
        wp = 2.0 * math.pi * self.f_pole
        self._lead_num = (self.k / wz, self.k)
        self._lead_den = (1.0 / wp, 1.0)
        self._lead = DiscreteLTI(self._lead_num, self._lead_den, self.h, self.prewarp_hz)
        kd = self.k * (1.0 / wz - 1.0 / wp)  # [N s/m] the lead's derivative gain
        self._derivative = DiscreteLTI((kd,), self._lead_den, self.h, self.prewarp_hz)
        self._wi = 2.0 * math.pi * float(self.f_int) if self.integral else 0.0
        self._c = 0.5 * self._wi * tustin_sample_time(self.h, self.prewarp_hz)
        self._integrator = ClampedIntegrator(self._c, self.integral_limit)

    @property
    def static_gain(self) -> float:
        """C(0) [N/m]: k without the integral, inf with it."""
        return math.inf if self.integral else self.k

    @property
    def high_frequency_gain(self) -> float:
        """C(s -> inf) = k f_pole / f_zero [N/m] (the PI factor tends to 1)."""
        return self.k * self.f_pole / self.f_zero

    @property
    def integral_term(self) -> float:
        """The integral term [N] of the last step (0 without integral)."""
        return self._integrator.value

    def step(self, error: float, velocity_error: float | None = None) -> float:
        """Position error [m] (and, with the tacho derivative, velocity error [m/s]) -> force
        [N]."""
        if self.uses_velocity_error:
            if velocity_error is None:
                raise ModelError(
                    "HapticMasterController with the tacho derivative needs the velocity error"
                )
            y = self.k * error + self._derivative.step(velocity_error)
        elif velocity_error is not None:
            raise ModelError(
                "HapticMasterController differentiates the position error itself; "
                "velocity_error is not used"
            )
        else:
            y = self._lead.step(error)
        if not self.integral:
            return y
        return y + self._integrator.step(y)

    def reset(self) -> None:
        self._lead.reset()
        self._derivative.reset()
        self._integrator.reset()

    def state(self) -> tuple[float, ...]:
        """(lead filter (or derivative low-pass) state [N], integral term [N])."""
        active = self._derivative if self.uses_velocity_error else self._lead
        return (*active.state(), self._integrator.value)

    def continuous_tf(self) -> TransferFunction:
        num = np.asarray(self._lead_num)
        den = np.asarray(self._lead_den)
        if self.integral:
            num = np.polymul(num, [1.0, self._wi])
            den = np.polymul(den, [1.0, 0.0])
        return tuple(float(v) for v in num), tuple(float(v) for v in den)

    def discrete_tf(self) -> TransferFunction:
        if self.uses_velocity_error:
            raise ModelError(
                "HapticMasterController with the tacho derivative has two inputs (e and the "
                "measured velocity error): no single discrete transfer function from e"
            )
        b = np.asarray(self._lead.b)
        a = np.asarray(self._lead.a)
        if self.integral:
            # 1 + c (1 + z^-1) / (1 - z^-1) = ((1 + c) + (c - 1) z^-1) / (1 - z^-1)
            b = np.polymul(b, [1.0 + self._c, self._c - 1.0])
            a = np.polymul(a, [1.0, -1.0])
        return tuple(float(v) for v in b), tuple(float(v) for v in a)
