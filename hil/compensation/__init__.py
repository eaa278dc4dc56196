"""Friction compensators for the trial loop, built on the shared friction library
(:mod:`friction`): see :mod:`hil.compensation.factory` for the kinds and their parameters."""

from hil.compensation.base import Compensator, CompensatorSum, ModelFeedforward
from hil.compensation.classic import ClassicCompensator
from hil.compensation.factory import COMPENSATORS, build_compensator
from hil.compensation.sinc import SincCompensator
from hil.reference.patterns import PatternClassifier, VelocityPattern  # the sinc's classifier

__all__ = [
    "COMPENSATORS",
    "ClassicCompensator",
    "Compensator",
    "CompensatorSum",
    "ModelFeedforward",
    "PatternClassifier",
    "SincCompensator",
    "VelocityPattern",
    "build_compensator",
]
