"""The nominal rigid-body plant at the nut, m x'' + b x' = u, and its exact discretization.

000's nominal plant P_n(s) = K_tau / (J s^2 + B s) (section 2.2, Table 1) written at the nut in
SI: m = J / R^2 [kg], b = B / R^2 [N s/m], input the force u [N] (the bench commands force; K_tau
is the drive's business), output the position x [m]. With the state s = (x, v):

    s_(k+1) = A s_k + B u_k         (zero-order hold over h: exact for a held force)

    A = [[1, (1 - a) m / b], [0, a]],    B = [(h - (1 - a) m / b) / b, (1 - a) / b],
    a = exp(-b h / m)                    (b = 0: A = [[1, h], [0, 1]], B = [h^2 / (2 m), h / m])

The b -> 0 limits are taken by series where b h / m is small, so the formulas stay accurate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from kernel.params import check_number

_OWNER = "RigidBody"


@dataclass(frozen=True)
class RigidBody:
    """m x'' + b x' = u: ``mass`` m [kg] > 0, ``viscous`` b [N s/m] >= 0."""

    mass: float
    viscous: float = 0.0

    def __post_init__(self) -> None:
        check_number(_OWNER, "mass", self.mass, "kg", above=0.0)
        check_number(_OWNER, "viscous", self.viscous, "N s/m", at_least=0.0)

    def zoh(
        self, h: float
    ) -> tuple[tuple[tuple[float, float], tuple[float, float]], tuple[float, float]]:
        """(A, B) of the zero-order-hold discretization over ``h`` [s] (see the module)."""
        check_number(_OWNER, "h", h, "s", above=0.0)
        m, b = self.mass, self.viscous
        z = b * h / m
        if z < 1e-6:  # series in z: (1 - a) / z and the B terms without cancellation
            one_minus_a_over_b = h / m * (1.0 - z / 2.0 + z * z / 6.0)
            b0 = h * h / m * (0.5 - z / 6.0 + z * z / 24.0)
        else:
            one_minus_a_over_b = -math.expm1(-z) / b
            b0 = (h - one_minus_a_over_b * m) / b
        a = 1.0 - b * one_minus_a_over_b
        return ((1.0, one_minus_a_over_b * m), (0.0, a)), (b0, one_minus_a_over_b)
