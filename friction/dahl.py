"""Dahl friction: a rate-independent first-order lag of the Coulomb force in displacement.

dF/dx = sigma0 (1 - (F / Fc) sign(v))^i            (002 section 3, Dahl 1968)

Written in the normalised distance to saturation in the direction of motion,
w = 1 - sign(v) F / Fc (0 <= w <= 2), and the travelled distance xi = |dx|, the law becomes
dw/dxi = -a w^i with a = sigma0 / Fc, which has the closed-form solutions

    i = 1:  w(xi) = w0 exp(-a xi)
    i < 1:  w(xi)^(1-i) = max(0, w0^(1-i) - (1-i) a xi)      (saturates after a finite distance)
    i > 1:  w(xi) = w0 (1 + (i-1) a xi w0^(i-1))^(-1/(i-1))

so a step at constant velocity is exact for any dt (dx = v dt) and |F| <= Fc always.
"""

from __future__ import annotations

import math

from friction.base import FrictionModel
from kernel.errors import ModelError

_EXP = math.exp


class DahlFriction(FrictionModel):
    """Dahl's model with Coulomb level ``coulomb`` Fc [N] (> 0), rest stiffness ``stiffness``
    sigma0 [N/m] (> 0, the slope dF/dx at F = 0) and shape ``exponent`` i [-] (> 0; 1 is Dahl's
    usual choice, i < 1 gives a finite presliding distance, i > 1 a slower approach).

    The force depends on the travelled path only (not on the speed); at v = 0 it is held.
    ``state()`` returns ``(F,)``, the friction force [N].
    """

    __slots__ = ("_a", "_case", "_fc", "_force", "_p", "_pinv", "coulomb", "exponent", "stiffness")

    def __init__(self, coulomb: float, stiffness: float, exponent: float = 1.0) -> None:
        if not coulomb > 0.0:
            raise ModelError(f"DahlFriction: coulomb must be > 0 N, got {coulomb!r}")
        if not stiffness > 0.0:
            raise ModelError(f"DahlFriction: stiffness must be > 0 N/m, got {stiffness!r}")
        if not exponent > 0.0 or math.isinf(exponent):
            raise ModelError(f"DahlFriction: exponent must be finite and > 0, got {exponent!r}")
        self.coulomb = float(coulomb)
        self.stiffness = float(stiffness)
        self.exponent = float(exponent)
        self._fc = self.coulomb
        self._a = self.stiffness / self.coulomb  # [1/m]
        if self.exponent == 1.0:
            self._case = 0
            self._p = 1.0
        elif self.exponent < 1.0:
            self._case = -1
            self._p = 1.0 - self.exponent  # w^p decreases linearly in xi
        else:
            self._case = 1
            self._p = self.exponent - 1.0
        self._pinv = 1.0 / self._p
        self._force = 0.0

    def step(self, velocity: float, dt: float) -> float:
        """Advance over ``dt`` [s] at ``velocity`` [m/s]; return the force [N] at the end."""
        if dt < 0.0:
            raise ModelError(f"DahlFriction.step: dt must be >= 0 s, got {dt!r}")
        if velocity == 0.0:
            return self._force
        fc = self._fc
        if velocity > 0.0:
            s = 1.0
            xi = velocity * dt
        else:
            s = -1.0
            xi = -velocity * dt
        w = 1.0 - s * self._force / fc
        if w <= 0.0:
            w = 0.0  # saturated in the direction of motion: a fixed point
        else:
            case = self._case
            if case == 0:
                w *= _EXP(-self._a * xi)
            elif case < 0:
                p = self._p
                base = w**p - p * self._a * xi
                w = base**self._pinv if base > 0.0 else 0.0
            else:
                p = self._p
                w *= (1.0 + p * self._a * xi * w**p) ** (-self._pinv)
        force = s * fc * (1.0 - w)
        self._force = force
        return force

    def reset(self) -> None:
        self._force = 0.0

    def state(self) -> tuple[float, ...]:
        return (self._force,)
