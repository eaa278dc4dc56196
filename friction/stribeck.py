"""Stribeck curve and the static Coulomb + viscous + Stribeck model, asymmetric by direction.

g(v) = Fc + (Fs - Fc) exp(-|v / vs|^ds)        (002 Table 5.1 form)
F(v) = sign(v) g(v) + Fv v

with a separate parameter set for positive and negative velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from friction.base import FrictionModel
from kernel.errors import ModelError

_exp = math.exp


@dataclass(frozen=True)
class StribeckParams:
    """One direction's static friction parameters.

    coulomb: Fc [N]; static: Fs [N] (break-away level, Fs >= Fc); viscous: Fv [N s/m];
    stribeck_velocity: vs [m/s] (> 0); shape: ds, the Stribeck exponent (> 0, 2 is Gaussian).
    """

    coulomb: float
    static: float
    viscous: float
    stribeck_velocity: float
    shape: float = 2.0

    def __post_init__(self) -> None:
        if self.coulomb < 0 or self.static < 0 or self.viscous < 0:
            raise ModelError("friction levels and viscous coefficient must be >= 0")
        if self.stribeck_velocity <= 0 or self.shape <= 0:
            raise ModelError("stribeck_velocity and shape must be > 0")


@dataclass(frozen=True)
class StribeckCurve:
    """The asymmetric Stribeck curve g(v) [N] (always >= 0) and viscous term Fv(v) v [N]."""

    positive: StribeckParams
    negative: StribeckParams
    _pos: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)
    _neg: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # (Fc, Fs - Fc, 1/vs, ds) per side, for the hot path of g(v)
        for name, p in (("_pos", self.positive), ("_neg", self.negative)):
            coeffs = (p.coulomb, p.static - p.coulomb, 1.0 / p.stribeck_velocity, p.shape)
            object.__setattr__(self, name, coeffs)

    @classmethod
    def symmetric(cls, params: StribeckParams) -> StribeckCurve:
        return cls(params, params)

    def side(self, velocity: float) -> StribeckParams:
        """The parameter set that applies at ``velocity`` (positive set at v = 0)."""
        return self.negative if velocity < 0.0 else self.positive

    def g(self, velocity: float) -> float:
        """Sliding friction level g(v) [N], without the viscous part."""
        fc, dfs, inv_vs, shape = self._neg if velocity < 0.0 else self._pos
        return fc + dfs * _exp(-(abs(velocity * inv_vs) ** shape))

    def viscous(self, velocity: float) -> float:
        """Viscous force Fv v [N] with the coefficient of the direction of motion."""
        p = self.negative if velocity < 0.0 else self.positive
        return p.viscous * velocity

    def steady_state(self, velocity: float) -> float:
        """Steady-state friction at constant velocity: sign(v) g(v) + Fv v [N] (0 at rest)."""
        if velocity == 0.0:
            return 0.0
        return math.copysign(self.g(velocity), velocity) + self.viscous(velocity)


class StaticFriction(FrictionModel):
    """Memoryless Coulomb + viscous + Stribeck friction; F(0) = 0."""

    def __init__(self, curve: StribeckCurve) -> None:
        self.curve = curve

    def step(self, velocity: float, dt: float) -> float:
        return self.curve.steady_state(velocity)

    def reset(self) -> None:
        return None
