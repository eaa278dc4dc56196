"""The sinc build-up of ball-screw rolling friction (000, eq. 3, 5, 6 and its appendix).

000 fits the rolling friction after a velocity reversal (case N2P) by

    u = 2 A0 sinc(pi sqrt(x / xs) - pi) - A0    for 0 <= x < xs;    u = A0 for x >= xs

with sinc(t) = sin(t) / t (sinc(0) = 1), x [m] the displacement since the zero-velocity point,
xs [m] the presliding length and A0 [N or N m] the Coulomb level. :func:`sinc_shape` is the
normalized build-up s(x) = sinc(pi sqrt(x / xs) - pi), rising from 0 at x = 0 to 1 at x = xs,
so u = A0 (2 s - 1).

When the stage stops and restarts in the same direction (P2P, N2N), the torque has fallen to
T_b and only the displacement delta is released; eq. 6, -2 A0 sinc(q) + A0 = T_b with
q = pi sqrt(delta / xs) - pi, is rewritten in the appendix as

    sin q = M q,    M = (A0 - T_b) / (2 A0),    0 < |q| < pi

and solved by Newton's method (g(q) = M q - sin q is convex on (0, pi)); then
delta = xs (1 - |q| / pi)^2. :func:`solve_sinc_ratio` and :func:`released_displacement` do
that. The emulator's :class:`~friction.rolling.RollingFriction` and the controller's sinc
compensator both build on these functions.
"""

from __future__ import annotations

import math

from kernel.errors import ModelError

_SIN = math.sin
_SQRT = math.sqrt
_PI = math.pi


def sinc(t: float) -> float:
    """sin(t) / t, 1 at t = 0 (000 eq. 3)."""
    return _SIN(t) / t if t != 0.0 else 1.0


def sinc_shape(x: float, xs: float) -> float:
    """The normalized sinc build-up s(x) [-]: 0 for x <= 0, sinc(pi sqrt(x / xs) - pi) for
    0 < x < xs, 1 for x >= xs (``x`` [m] displacement, ``xs`` [m] > 0 presliding length)."""
    if x <= 0.0:
        return 0.0
    if x >= xs:
        return 1.0
    t = _PI * (_SQRT(x / xs) - 1.0)
    return _SIN(t) / t


def solve_sinc_ratio(m: float, *, tol: float = 1e-15, max_iter: int = 60) -> float:
    """The root q in (0, pi) of sin q = m q, for 0 < m < 1 (000 appendix, eq. A3).

    Newton's method on g(q) = m q - sin q from q0 = pi: g is convex on (0, pi), g(pi) > 0
    and g' > 0 between the root and pi, so the iterates decrease monotonically to the root.

    :raises ModelError: for m outside (0, 1): there is no root in (0, pi) (m >= 1 has only
        q = 0, m <= 0 none below pi).
    """
    if not (0.0 < m < 1.0):
        raise ModelError(
            f"sin q = M q has a root in (0, pi) only for 0 < M < 1, got M = {m!r} "
            "(M = (A0 - T_b) / (2 A0): the torque T_b must lie strictly inside (-A0, A0))"
        )
    q = _PI
    for _ in range(max_iter):
        step = (m * q - _SIN(q)) / (m - math.cos(q))
        q -= step
        if abs(step) <= tol * q:
            break
    return q


def released_displacement(torque: float, amplitude: float, xs: float) -> float:
    """The displacement delta [m] released when the torque fell from A0 to ``torque`` T_b
    (000 eq. 6): delta = xs (1 - q / pi)^2 with sin q = M q, M = (A0 - T_b) / (2 A0).

    ``amplitude`` A0 > 0 and ``torque`` in the same unit, strictly inside (-A0, A0);
    ``xs`` [m] > 0. Raises :class:`~kernel.errors.ModelError` otherwise."""
    if not amplitude > 0.0 or not xs > 0.0:
        raise ModelError(f"A0 and xs must be > 0, got A0 = {amplitude!r}, xs = {xs!r}")
    q = solve_sinc_ratio((amplitude - torque) / (2.0 * amplitude))
    return xs * (1.0 - q / _PI) ** 2
