"""Friction models shared by the emulated drive (ground truth) and the controller (compensators)."""

from friction.base import FrictionModel
from friction.dahl import DahlFriction
from friction.gms import GMSElementParams, GMSFriction
from friction.lugre import LuGreFriction
from friction.position import FrictionProfile
from friction.rolling import RollingFriction
from friction.stribeck import StaticFriction, StribeckCurve, StribeckParams

__all__ = [
    "DahlFriction",
    "FrictionModel",
    "FrictionProfile",
    "GMSElementParams",
    "GMSFriction",
    "LuGreFriction",
    "RollingFriction",
    "StaticFriction",
    "StribeckCurve",
    "StribeckParams",
]
