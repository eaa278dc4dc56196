"""LuGre friction (Canudas de Wit et al. 1995) with an exact constant-velocity update.

    dz/dt = v - sigma0 |v| z / g(v)
    F     = sigma0 z + sigma1 dz/dt + sigma2 v

z [m] is the mean bristle deflection, g(v) [N] the Stribeck curve (without the viscous part).

For constant v over a step of length h the state equation is linear in z with the rate
lambda = sigma0 |v| / g(v) [1/s] and the fixed point z_ss = sign(v) g(v) / sigma0 [m], so

    z(h) = z_ss + (z0 - z_ss) exp(-lambda h)

which is 002's discrete update z_k = -a1 z_{k-1} + b0 v_k with a1 = -exp(-|v| h / g'),
b0 = g' (1 + a1) / |v| and g' = g / sigma0. It is exact for any h and cannot diverge
(explicit Euler does for |v| > 2 g / (sigma0 h)). dz/dt is evaluated at the end state:
dz/dt = lambda (z_ss - z(h)).
"""

from __future__ import annotations

import math

from friction.base import FrictionModel
from friction.stribeck import StribeckCurve
from kernel.errors import ModelError

_EXP = math.exp


def _check_curve_positive(curve: StribeckCurve, owner: str) -> None:
    """g(v) >= min(Fc, Fs) on each side; the models divide by it, so it must be > 0."""
    for name, p in (("positive", curve.positive), ("negative", curve.negative)):
        if not min(p.coulomb, p.static) > 0.0:
            raise ModelError(
                f"{owner}: curve.{name} needs coulomb > 0 and static > 0 N so that g(v) > 0, "
                f"got coulomb={p.coulomb!r}, static={p.static!r}"
            )


class LuGreFriction(FrictionModel):
    """LuGre model on a :class:`StribeckCurve`.

    curve: g(v) [N] and, unless ``sigma2_viscous`` is given, the viscous force Fv v [N];
    sigma0: bristle stiffness [N/m] (> 0); sigma1: bristle damping [N s/m] (>= 0);
    sigma2_viscous: optional viscous coefficient [N s/m] (>= 0) used for both directions
    instead of the curve's direction-dependent Fv.

    At v = 0 the bristles hold: F = sigma0 z. ``state()`` returns ``(z, dz/dt)`` in [m] and
    [m/s], both at the end of the last step.
    """

    __slots__ = (
        "_g",
        "_vneg",
        "_vpos",
        "_z",
        "_zdot",
        "curve",
        "sigma0",
        "sigma1",
        "sigma2_viscous",
    )

    def __init__(
        self,
        curve: StribeckCurve,
        sigma0: float,
        sigma1: float,
        sigma2_viscous: float | None = None,
    ) -> None:
        _check_curve_positive(curve, "LuGreFriction")
        if not sigma0 > 0.0 or math.isinf(sigma0):
            raise ModelError(f"LuGreFriction: sigma0 must be finite and > 0 N/m, got {sigma0!r}")
        if not sigma1 >= 0.0:
            raise ModelError(f"LuGreFriction: sigma1 must be >= 0 N s/m, got {sigma1!r}")
        if sigma2_viscous is not None and not sigma2_viscous >= 0.0:
            raise ModelError(
                f"LuGreFriction: sigma2_viscous must be >= 0 N s/m or None, got {sigma2_viscous!r}"
            )
        self.curve = curve
        self.sigma0 = float(sigma0)
        self.sigma1 = float(sigma1)
        self.sigma2_viscous = None if sigma2_viscous is None else float(sigma2_viscous)
        self._g = curve.g
        if self.sigma2_viscous is None:
            self._vpos = curve.positive.viscous
            self._vneg = curve.negative.viscous
        else:
            self._vpos = self._vneg = self.sigma2_viscous
        self._z = 0.0
        self._zdot = 0.0

    def step(self, velocity: float, dt: float) -> float:
        """Advance over ``dt`` [s] at ``velocity`` [m/s]; return the force [N] at the end."""
        if dt < 0.0:
            raise ModelError(f"LuGreFriction.step: dt must be >= 0 s, got {dt!r}")
        s0 = self.sigma0
        if velocity == 0.0:
            self._zdot = 0.0
            return s0 * self._z
        g = self._g(velocity)
        if velocity > 0.0:
            rate = s0 * velocity / g
            z_ss = g / s0
            viscous = self._vpos * velocity
        else:
            rate = -s0 * velocity / g
            z_ss = -g / s0
            viscous = self._vneg * velocity
        z = z_ss + (self._z - z_ss) * _EXP(-rate * dt)
        zdot = rate * (z_ss - z)
        self._z = z
        self._zdot = zdot
        return s0 * z + self.sigma1 * zdot + viscous

    def reset(self) -> None:
        self._z = 0.0
        self._zdot = 0.0

    def state(self) -> tuple[float, ...]:
        return (self._z, self._zdot)
