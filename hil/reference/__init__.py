"""Position references with velocity and acceleration (pure functions of time, SI units).

- :class:`ReversalTrajectory`: 002's velocity reversals at constant acceleration;
- :class:`SineReference`: a sine that starts at rest (000's 10 mm, 1 and 5 m/min);
- :class:`CsvReference`: a user's ``time,position`` CSV through a C2 cubic spline;
- :class:`StopsReference`: runs in one direction with stops between them (000's P2P, N2N);
- :class:`IrregularReference`: a seeded smooth random profile with reversals and stops (000);
- :func:`build_reference`: the factory for trial files.
"""

from hil.reference.base import Reference, ReferenceSample
from hil.reference.csv_reference import CsvReference, read_profile
from hil.reference.factory import build_reference
from hil.reference.irregular import IrregularReference
from hil.reference.reversal import Phase, ReversalTrajectory
from hil.reference.sine import SineReference
from hil.reference.smooth import Segment, SmoothProfile, ZeroVelocity
from hil.reference.stops import StopsReference

__all__ = [
    "CsvReference",
    "IrregularReference",
    "Phase",
    "Reference",
    "ReferenceSample",
    "ReversalTrajectory",
    "Segment",
    "SineReference",
    "SmoothProfile",
    "StopsReference",
    "ZeroVelocity",
    "build_reference",
    "read_profile",
]
