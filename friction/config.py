"""Friction parameters as TOML tables: one reader for the emulator's presets (ground truth) and
the trial files (compensators), so both sides spell and check them the same way.

Tables: ``positive`` / ``negative`` (Stribeck sides: coulomb, static, viscous,
stribeck_velocity, shape; ``negative`` defaults to ``positive``), ``gms`` (stiffnesses and
either fractions or saturation_forces, attraction, presliding_damping), ``lugre`` (sigma0,
sigma1).
"""

from __future__ import annotations

from dataclasses import dataclass

from friction.gms import GMSElementParams, GMSFriction
from friction.lugre import LuGreFriction
from friction.stribeck import StribeckCurve, StribeckParams
from kernel.tables import Table


@dataclass(frozen=True)
class GMSParams:
    """Generalized Maxwell-slip elements: stiffnesses [N/m], fractions alpha_i (sum 1),
    attraction C [N/s], presliding damping sigma1 [N s/m]."""

    stiffnesses: tuple[float, ...]
    fractions: tuple[float, ...]
    attraction: float
    presliding_damping: float = 0.0

    def model(self, curve: StribeckCurve) -> GMSFriction:
        elements = [
            GMSElementParams(k, a) for k, a in zip(self.stiffnesses, self.fractions, strict=True)
        ]
        return GMSFriction(curve, elements, self.attraction, self.presliding_damping)


@dataclass(frozen=True)
class LuGreParams:
    """LuGre bristle stiffness sigma0 [N/m] and micro-damping sigma1 [N s/m]."""

    sigma0: float
    sigma1: float

    def model(self, curve: StribeckCurve) -> LuGreFriction:
        return LuGreFriction(curve, self.sigma0, self.sigma1)


def read_stribeck_side(t: Table) -> StribeckParams:
    """One direction's Coulomb, static, viscous and Stribeck parameters."""
    p = StribeckParams(
        coulomb=t.number("coulomb", at_least=0.0, unit="N"),
        static=t.number("static", at_least=0.0, unit="N"),
        viscous=t.number("viscous", 0.0, at_least=0.0, unit="N s/m"),
        stribeck_velocity=t.number("stribeck_velocity", above=0.0, unit="m/s"),
        shape=t.number("shape", 2.0, above=0.0),
    )
    if p.static < p.coulomb:
        raise t.error(
            "static", f"{p.static:g} N is below coulomb {p.coulomb:g} N: expected static >= coulomb"
        )
    t.finish()
    return p


def read_stribeck_curve(t: Table) -> StribeckCurve:
    """The ``positive`` table and the optional ``negative`` one of ``t``."""
    positive_t = t.table("positive")
    assert positive_t is not None
    negative_t = t.table("negative", required=False)
    positive = read_stribeck_side(positive_t)
    negative = read_stribeck_side(negative_t) if negative_t is not None else positive
    return StribeckCurve(positive, negative)


def read_gms_elements(g: Table) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Stiffnesses [N/m] and fractions alpha_i (sum 1) of GMS elements, from ``stiffnesses``
    and exactly one of ``fractions`` or ``saturation_forces`` (W_i [N], alpha_i = W_i / sum W)."""
    stiff = g.numbers("stiffnesses", min_length=1, above=0.0, unit="N/m")
    if g.has("fractions") == g.has("saturation_forces"):
        raise g.error(
            "fractions", "give exactly one of fractions (alpha_i) or saturation_forces (W_i)"
        )
    if g.has("fractions"):
        fractions = g.numbers("fractions", length=len(stiff), above=0.0)
        if abs(sum(fractions) - 1.0) > 1e-6:
            raise g.error("fractions", f"must sum to 1, sum is {sum(fractions):.6g}")
    else:
        w = g.numbers("saturation_forces", length=len(stiff), above=0.0, unit="N")
        fractions = tuple(x / sum(w) for x in w)
    return stiff, fractions


def read_gms(g: Table, *, finish: bool = True) -> GMSParams:
    """A ``gms`` table: elements (:func:`read_gms_elements`), attraction, presliding_damping."""
    stiff, fractions = read_gms_elements(g)
    params = GMSParams(
        stiffnesses=stiff,
        fractions=fractions,
        attraction=g.number("attraction", above=0.0, unit="N/s"),
        presliding_damping=g.number("presliding_damping", 0.0, at_least=0.0, unit="N s/m"),
    )
    if finish:
        g.finish()
    return params


def read_lugre(t: Table) -> LuGreParams:
    """A ``lugre`` table: sigma0 [N/m] and sigma1 [N s/m]."""
    params = LuGreParams(
        sigma0=t.number("sigma0", above=0.0, unit="N/m"),
        sigma1=t.number("sigma1", 0.0, at_least=0.0, unit="N s/m"),
    )
    t.finish()
    return params
