"""Arctan-smoothed static friction: the regular and the one-sided model of 002 section 6.2.

Regular (002 eq. 6.5, used at Moog FCS):

    F = Fc^d (2 / pi) arctan(alpha v) + Fv^d v,    d = sign(v)

One-sided (002 section 6.2 and its appendix code): while braking to zero the full static
model (Coulomb, viscous and Stribeck, :class:`~friction.stribeck.StribeckCurve`) is kept
and, at rest, its last force held; at a velocity reversal the model enters an arctan domain
where, moving in direction d, the force builds up from that held level F_0 to the new
direction's Coulomb level:

    F = F_0 + (d Fc^d - F_0) (2 / pi) arctan(alpha |v|) + Fv^d v

and it returns to the static model once the build-up has covered ``release_fraction`` of its
swing, i.e. at |v| >= tan(release_fraction pi / 2) / alpha (the code's ``m_VelArctan``; 002
gives no value, 0.98 is this bench's choice). The first motion from rest builds up from 0 the
same way (the regular arctan of eq. 6.5); a stop and restart in the same direction stays
static. Deviations from 002's appendix code, which re-enters the arctan domain at every sign
change of the velocity (to and from zero), outputs 0 at v = 0 and starts the build-up at the
old direction's Coulomb level (-(Fc - F_m)): here the build-up starts where the force was, so
the compensation is continuous at the reversal (the static model brakes to the Stribeck level
Fs, not Fc), and a stop without reversal does not start a build-up.

alpha [s/m] is the slope (002 tuned 970 s/m at 0.1 m/s^2). Both models are stepped with the
velocity they compensate (the reference velocity, as in 002 figure 6.1).
"""

from __future__ import annotations

import math

from friction.base import FrictionModel
from friction.stribeck import StribeckCurve
from kernel.errors import ModelError

_ATAN = math.atan
_TWO_OVER_PI = 2.0 / math.pi


def _check_slope(owner: str, alpha: float) -> float:
    if not (alpha > 0.0 and math.isfinite(alpha)):
        raise ModelError(
            f"{owner}: the arctan slope alpha must be finite and > 0 s/m, got {alpha!r}"
        )
    return float(alpha)


class ArctanFriction(FrictionModel):
    """002 eq. 6.5: Fc (2/pi) arctan(alpha v) + Fv v per direction; memoryless, 0 at rest."""

    def __init__(self, curve: StribeckCurve, alpha: float) -> None:
        self.curve = curve
        self.alpha = _check_slope("ArctanFriction", alpha)

    def step(self, velocity: float, dt: float) -> float:
        p = self.curve.side(velocity)
        return p.coulomb * _TWO_OVER_PI * _ATAN(self.alpha * velocity) + p.viscous * velocity

    def reset(self) -> None:
        return None


class OneSidedArctanFriction(FrictionModel):
    """002's one-sided arctan model (see the module docstring).

    ``state()`` is ``(in_arctan_domain, last_direction)``: 1.0 / 0.0, and +-1.0 (0.0 before
    the first motion).
    """

    def __init__(self, curve: StribeckCurve, alpha: float, release_fraction: float = 0.98) -> None:
        owner = "OneSidedArctanFriction"
        self.curve = curve
        self.alpha = _check_slope(owner, alpha)
        if not 0.0 < release_fraction < 1.0:
            raise ModelError(
                f"{owner}: release_fraction must be in (0, 1), got {release_fraction!r}"
            )
        self.release_fraction = float(release_fraction)
        self.release_velocity = math.tan(0.5 * math.pi * release_fraction) / self.alpha
        """[m/s] |v| at which the arctan domain hands back to the static model."""
        self._in_arctan = False
        self._direction = 0.0  # sign of the last non-zero velocity
        self._start = 0.0  # [N] the level the arctan domain builds up from
        self._last = 0.0  # [N] the last force returned

    def step(self, velocity: float, dt: float) -> float:
        old_direction = self._direction
        if velocity == 0.0:  # braked to rest: the last force is held
            return self._last
        d = 1.0 if velocity > 0.0 else -1.0
        self._direction = d
        if d != old_direction:  # a velocity reversal, or the first motion from rest
            self._in_arctan = True
            self._start = self._last  # build up from the level held (0 before any motion)
        elif self._in_arctan and abs(velocity) >= self.release_velocity:
            self._in_arctan = False
        if self._in_arctan:
            new = self.curve.side(d)
            build = _TWO_OVER_PI * _ATAN(self.alpha * abs(velocity))
            force = self._start + (d * new.coulomb - self._start) * build + new.viscous * velocity
        else:
            force = self.curve.steady_state(velocity)
        self._last = force
        return force

    def reset(self) -> None:
        self._in_arctan = False
        self._direction = 0.0
        self._start = 0.0
        self._last = 0.0

    def state(self) -> tuple[float, ...]:
        return (1.0 if self._in_arctan else 0.0, self._direction)
