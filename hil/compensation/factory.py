"""Compensators from a trial's ``[compensator]`` table (or ``--compensator NAME``).

Every kind reads its parameters strictly (unknown or out-of-range keys fail with the file and
the key). Tables shared by several kinds: ``positive`` / ``negative`` (the asymmetric Stribeck
curve of 002 Table 5.1: coulomb, static, viscous, stribeck_velocity, shape; ``negative``
defaults to ``positive``), ``gms`` (002 Table 6.1: stiffnesses and fractions or
saturation_forces, attraction, presliding_damping), ``lugre`` (sigma0, sigma1).

The kinds and their keys are listed in :data:`hil.kinds.COMPENSATORS` (and by ``hil presets``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from friction import GMSElementParams, GMSFriction, StaticFriction
from friction.arctan import ArctanFriction, OneSidedArctanFriction
from friction.config import read_gms, read_gms_elements, read_lugre, read_stribeck_curve
from hil.compensation.base import Compensator, CompensatorSum, ModelFeedforward
from hil.compensation.classic import ClassicCompensator
from hil.compensation.sinc import SincCompensator
from hil.kinds import COMPENSATORS as KINDS
from hil.kinds import kind_names
from hil.reference.patterns import DEFAULT_EPSILON
from kernel.errors import ConfigError, ModelError
from kernel.tables import Table

COMPENSATORS: tuple[str, ...] = kind_names(KINDS)


def _required(t: Table, name: str) -> Table:
    sub = t.table(name)
    assert sub is not None  # required=True raises instead of returning None
    return sub


def _elements(stiffnesses: Sequence[float], fractions: Sequence[float]) -> list[GMSElementParams]:
    return [GMSElementParams(k, a) for k, a in zip(stiffnesses, fractions, strict=True)]


def _build(kind: str, t: Table, h: float) -> Compensator | None:
    if kind == "none":
        return None
    if kind == "sinc":
        return SincCompensator(
            amplitude=t.number("amplitude", above=0.0, unit="N"),
            presliding_displacement=t.number("presliding_displacement", above=0.0, unit="m"),
            epsilon=t.number("epsilon", DEFAULT_EPSILON, above=0.0, unit="m/s"),
            decay_displacement=t.number("decay_displacement", 1e-3, above=0.0, unit="m"),
            viscous=t.number("viscous", 0.0, at_least=0.0, unit="N s/m"),
        )
    curve = read_stribeck_curve(t)
    if kind == "static":
        return ModelFeedforward(StaticFriction(curve), h)
    if kind == "classic":
        return ClassicCompensator(curve)
    if kind == "arctan":
        alpha = t.number("alpha", above=0.0, unit="s/m")
        return ModelFeedforward(ArctanFriction(curve, alpha), h)
    if kind == "one-sided-arctan":
        alpha = t.number("alpha", above=0.0, unit="s/m")
        release = t.number("release_fraction", 0.98, above=0.0, below=1.0)
        return ModelFeedforward(OneSidedArctanFriction(curve, alpha, release), h)
    if kind == "lugre":
        return ModelFeedforward(read_lugre(_required(t, "lugre")).model(curve), h)
    if kind == "gms":
        return ModelFeedforward(read_gms(_required(t, "gms")).model(curve), h)
    if kind == "gms-directional":
        positive = read_gms(_required(t, "gms"))
        neg_t = _required(t, "gms_negative")
        neg_stiff, neg_fractions = read_gms_elements(neg_t)
        neg_t.finish()
        if len(neg_stiff) != len(positive.stiffnesses):
            raise neg_t.error(
                "stiffnesses",
                f"{len(positive.stiffnesses)} elements, as in the positive set, got "
                f"{len(neg_stiff)}",
            )
        model = GMSFriction(
            curve,
            _elements(positive.stiffnesses, positive.fractions),
            positive.attraction,
            positive.presliding_damping,
            negative=_elements(neg_stiff, neg_fractions),
        )
        return ModelFeedforward(model, h)
    if kind == "static+gms":
        gms_t = _required(t, "gms")
        gms_curve = read_stribeck_curve(gms_t)
        gms = read_gms(gms_t).model(gms_curve)
        return CompensatorSum(
            [ModelFeedforward(StaticFriction(curve), h), ModelFeedforward(gms, h)]
        )
    raise AssertionError(kind)  # unreachable: the kind was checked against COMPENSATORS


def build_compensator(
    kind: str, params: Mapping[str, Any], source: str, h: float
) -> Compensator | None:
    """The compensator ``kind`` with its ``[compensator]`` table ``params`` (None for none),
    stepped every ``h`` [s]; errors name ``source`` and the key."""
    t = Table({"kind": kind, **params}, source, "compensator")
    kind = t.string("kind", choices=COMPENSATORS)
    try:
        compensator = _build(kind, t, h)
    except ModelError as err:
        raise ConfigError(
            source, "compensator", f"parameters a {kind} compensator accepts ({err})"
        ) from err
    t.finish()
    return compensator
