"""Ground-truth friction of an emulated axis: a model of the shared library times a
position-dependent profile (screw misalignment, irregular break-away), built from a preset.

The very same model classes serve the controller as compensators; only the parameters differ.
"""

from __future__ import annotations

from drive_emulator.params import FrictionParams
from friction import (
    FrictionModel,
    FrictionProfile,
    RollingFriction,
    StaticFriction,
)


class NoFriction(FrictionModel):
    """A frictionless axis (for tests of the mechanics alone)."""

    def step(self, velocity: float, dt: float) -> float:
        return 0.0

    def reset(self) -> None:
        return None


class FrictionTruth:
    """F_true(x, v) = s(x) * model.step(v, h) [N], and the bounds the integrator checks.

    max_stiffness [N/m] and max_damping [N s/m] bound the model's tangent stiffness and damping
    (times the largest profile scale), for the stability check of the explicit coupling.
    """

    def __init__(
        self,
        model: FrictionModel,
        profile: FrictionProfile,
        max_stiffness: float,
        max_damping: float,
    ) -> None:
        self.model = model
        self.profile = profile
        self.max_stiffness = max_stiffness
        self.max_damping = max_damping
        self._uniform = profile.is_uniform

    def step(self, position: float, velocity: float, dt: float) -> float:
        """Advance over dt [s] at velocity [m/s], ending at position [m]; return force [N]."""
        force = self.model.step(velocity, dt)
        if self._uniform:
            return force
        return self.profile.scale(position) * force

    def scale_at(self, position: float) -> float:
        """The profile's friction scale s(x) at position [m] (1 for a uniform profile)."""
        return 1.0 if self._uniform else self.profile.scale(position)

    def reset(self) -> None:
        self.model.reset()


def build_friction_truth(p: FrictionParams, seed: int) -> FrictionTruth:
    """The friction truth a preset describes; ``seed`` fixes the irregular position profile."""
    v = p.variation
    if v.trend > 0.0 or v.spread > 0.0:
        profile = FrictionProfile(
            trend=v.trend,
            spread=v.spread,
            shortest_wavelength=v.shortest_wavelength,
            longest_wavelength=v.longest_wavelength,
            stroke=v.stroke,
            seed=seed,
        )
    else:
        profile = FrictionProfile.uniform()
    top = profile.max_scale
    viscous = 0.0
    if p.curve is not None:
        viscous = max(p.curve.positive.viscous, p.curve.negative.viscous)
    model: FrictionModel
    if p.kind == "gms":
        assert p.curve is not None and p.gms is not None
        g = p.gms
        model = g.model(p.curve)
        return FrictionTruth(
            model, profile, top * sum(g.stiffnesses), top * (g.presliding_damping + viscous)
        )
    if p.kind == "lugre":
        assert p.curve is not None and p.lugre is not None
        model = p.lugre.model(p.curve)
        return FrictionTruth(model, profile, top * p.lugre.sigma0, top * (p.lugre.sigma1 + viscous))
    if p.kind == "rolling":
        assert p.rolling is not None
        r = p.rolling
        model = RollingFriction(r.amplitude, r.presliding_displacement, viscous=r.viscous)
        chord = model.max_stiffness
        return FrictionTruth(model, profile, top * chord, top * r.viscous)
    if p.kind == "static":
        assert p.curve is not None
        return FrictionTruth(StaticFriction(p.curve), profile, 0.0, top * viscous)
    return FrictionTruth(NoFriction(), profile, 0.0, 0.0)
