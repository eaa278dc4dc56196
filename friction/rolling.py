"""Rolling friction of a ball screw as a sinc-shaped, rate-independent hysteresis (000).

Zhu & Fujimoto (000, eq. 5) fit the friction after a velocity reversal from -A0 (case N2P) by

    u = 2 A0 sinc(pi sqrt(x / xs) - pi) - A0    for 0 <= x < xs,    u = A0 for x >= xs

with sinc(t) = sin(t) / t, x the displacement since the reversal and xs the presliding length.
Here that curve is the branch of a Masing hysteresis in the displacement x (x = integral v dt):

    S(xi) = 2 A0 sinc(pi sqrt(xi / xs) - pi),  0 <= xi < xs;    S(xi) = 2 A0,  xi >= xs

After a reversal at (x_r, F_r), moving in direction d = +-1, the force is

    F = F_r + d S(d (x - x_r)),    clipped to |F| <= A0.

A full reversal from -A0 is exactly eq. 5. A reversal from an intermediate level (the P2P/N2N
non-reversal case of 000, where the force fell to T_b while the released displacement delta
was travelled back) re-builds to A0 after exactly delta, the root of 000's
sin q = M q, M = (A0 - T_b) / (2 A0), q = pi - pi sqrt(delta / xs).

Memory (Masing's extended rules, return-point memory): reversal points are kept on a stack;
when a branch meets the branch it left (an inner loop closes), the inner reversal pair is
wiped out and the older branch continues; reaching +-A0 wipes all memory. From the virgin state
(after ``reset``) the force follows the virgin curve F = sign(x) S(2 |x|) / 2, which saturates
at |x| = xs / 2; the first branch off the virgin curve rejoins it at the mirror point.
A branch is followed until it meets its parent (force comparison), so memory that had to be
dropped (more than ``memory`` nested reversals; the oldest inner pair goes) never makes the
force jump.

Finite stiffness: S has an infinite slope at xi = 0 (S ~ 2 A0 sqrt(xi / xs)). Below
xi_lin = linear_fraction * xs S is replaced by its chord, S(xi) = S(xi_lin) xi / xi_lin, so the
presliding stiffness right after a reversal is finite: S(xi_lin) / xi_lin [N/m]
(about 2 A0 / sqrt(xi_lin xs)). The modified S stays concave, so the rules above still hold.

Parameters: amplitude A0 [N] (> 0), presliding_displacement xs [m] (> 0), viscous [N s/m]
(>= 0, adds Fv v), linear_fraction [-] in (0, 1). The force does not depend on the speed except
for the viscous term; at v = 0 it is held.
"""

from __future__ import annotations

import math

from friction.base import FrictionModel
from friction.sinc import sinc_shape
from kernel.errors import ModelError


class RollingFriction(FrictionModel):
    """Sinc-branch Masing hysteresis of 000 (see the module docstring).

    ``state()`` returns ``(x, F_h, d, n)``: the integrated displacement x [m] since reset, the
    hysteresis force F_h [N] (without the viscous part), the last direction of motion d
    (+1.0, -1.0, or 0.0 before the first motion) and the number n of stored reversal points.
    """

    __slots__ = (
        "_a0",
        "_dir",
        "_force",
        "_fr",
        "_n",
        "_origin",
        "_saturated",
        "_slin",
        "_two_a0",
        "_virgin",
        "_x",
        "_xlin",
        "_xr",
        "_xs",
        "amplitude",
        "linear_fraction",
        "memory",
        "presliding_displacement",
        "viscous",
    )

    def __init__(
        self,
        amplitude: float,
        presliding_displacement: float,
        viscous: float = 0.0,
        linear_fraction: float = 1e-3,
        memory: int = 256,
    ) -> None:
        if not amplitude > 0.0 or math.isinf(amplitude):
            raise ModelError(
                f"RollingFriction: amplitude must be finite and > 0 N, got {amplitude!r}"
            )
        if not presliding_displacement > 0.0 or math.isinf(presliding_displacement):
            raise ModelError(
                "RollingFriction: presliding_displacement must be finite and > 0 m, "
                f"got {presliding_displacement!r}"
            )
        if not viscous >= 0.0 or math.isinf(viscous):
            raise ModelError(
                f"RollingFriction: viscous must be finite and >= 0 N s/m, got {viscous!r}"
            )
        if not 0.0 < linear_fraction < 1.0:
            raise ModelError(
                f"RollingFriction: linear_fraction must be in (0, 1), got {linear_fraction!r}"
            )
        if memory < 4:
            raise ModelError(
                f"RollingFriction: memory must be >= 4 reversal points, got {memory!r}"
            )
        self.amplitude = float(amplitude)
        self.presliding_displacement = float(presliding_displacement)
        self.viscous = float(viscous)
        self.linear_fraction = float(linear_fraction)
        self.memory = int(memory)
        self._a0 = self.amplitude
        self._two_a0 = 2.0 * self.amplitude
        self._xs = self.presliding_displacement
        self._xlin = self.linear_fraction * self._xs
        self._slin = 0.0
        self._slin = self.branch(self._xlin) / self._xlin  # chord slope [N/m]
        self._xr = [0.0] * self.memory
        self._fr = [0.0] * self.memory
        self._n = 0
        self._x = 0.0
        self._force = 0.0
        self._dir = 0.0
        self._origin = 0.0
        self._virgin = True
        self._saturated = False

    # ----------------------------------------------------------------- curve

    def branch(self, xi: float) -> float:
        """The full-swing branch S(xi) [N] at the displacement xi [m] since a reversal (xi >= 0),
        with the chord below xi_lin; 0 <= S <= 2 A0."""
        if xi <= 0.0:
            return 0.0
        if xi >= self._xs:
            return self._two_a0
        if xi < self._xlin:
            return self._slin * xi
        return self._two_a0 * sinc_shape(xi, self._xs)

    def virgin_curve(self, x: float) -> float:
        """The virgin curve F = sign(x) S(2 |x|) / 2 [N] (x [m] from the reset position)."""
        if x >= 0.0:
            return 0.5 * self.branch(2.0 * x)
        return -0.5 * self.branch(-2.0 * x)

    @property
    def max_stiffness(self) -> float:
        """The largest tangent stiffness dF/dx [N/m] anywhere: the chord slope
        S(xi_lin) / xi_lin that applies right after a reversal (S is concave)."""
        return self._slin

    # ------------------------------------------------------------------ step

    def step(self, velocity: float, dt: float) -> float:
        """Advance over ``dt`` [s] at ``velocity`` [m/s]; return the force [N] at the end."""
        if dt < 0.0:
            raise ModelError(f"RollingFriction.step: dt must be >= 0 s, got {dt!r}")
        if velocity == 0.0:
            return self._force
        d = 1.0 if velocity > 0.0 else -1.0
        if d != self._dir:
            if self._dir != 0.0:
                self._push(self._x, self._force)
            self._dir = d
        x = self._x + velocity * dt
        self._x = x
        force = self._evaluate(x, d)
        self._force = force
        return force + self.viscous * velocity

    def _push(self, x: float, force: float) -> None:
        """Store a reversal point (x [m], F [N])."""
        n = self._n
        if n == self.memory:
            # Drop the oldest inner pair (indices 1, 2), keeping the bottom and the
            # alternation of directions; the force comparison in _evaluate keeps F continuous.
            xr = self._xr
            fr = self._fr
            del xr[1:3]
            del fr[1:3]
            xr.extend((0.0, 0.0))
            fr.extend((0.0, 0.0))
            n -= 2
        self._xr[n] = x
        self._fr[n] = force
        self._n = n + 1
        self._saturated = False

    def _evaluate(self, x: float, d: float) -> float:
        """Force on the current curve at x, popping closed inner loops."""
        a0 = self._a0
        xr = self._xr
        fr = self._fr
        branch = self.branch
        while True:
            if self._saturated:
                return d * a0
            n = self._n
            if n == 0:
                # on the virgin curve (only reachable while virgin)
                u = x - self._origin
                if 2.0 * abs(u) >= self._xs:
                    self._saturated = True
                    self._virgin = False
                    return d * a0
                return self.virgin_curve(u)
            top = n - 1
            f = fr[top] + d * branch(d * (x - xr[top]))
            if n == 1 and self._virgin:
                # first branch off the virgin curve: rejoins it at the mirror point
                if d * (x - (2.0 * self._origin - xr[0])) >= 0.0:
                    self._n = 0
                    continue
                return f
            if d * f >= a0:
                self._n = 0
                self._saturated = True
                self._virgin = False
                return d * a0
            if n >= 3:
                parent = fr[top - 2] + d * branch(d * (x - xr[top - 2]))
            elif self._virgin:
                parent = self.virgin_curve(x - self._origin)
            else:
                parent = d * a0
            if d * (f - parent) >= 0.0:
                self._n = n - 2 if n >= 3 else 0
                if self._n == 0 and not self._virgin:
                    self._saturated = True
                continue
            return f

    def reset(self) -> None:
        self._n = 0
        self._x = 0.0
        self._force = 0.0
        self._dir = 0.0
        self._origin = 0.0
        self._virgin = True
        self._saturated = False

    def state(self) -> tuple[float, ...]:
        return (self._x, self._force, self._dir, float(self._n))
