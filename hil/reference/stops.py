"""Runs in one direction with stops between them: 000's non-reversal patterns P2P and N2N.

000 (``000_5904ac4999d16f6e.txt``, figure 11 and section 4) evaluates its compensator on a P2P
pattern, positive velocity down to zero and positive again, and names N2N as its mirror; the
text gives no numbers for that reference. This one is, with s = +1 ("positive") or -1
("negative"), v the peak velocity, a the peak acceleration and T = 2 v / a:

=========  ===========  ==============================================
phase      duration     velocity
=========  ===========  ==============================================
start      T            0 -> s v (raised-cosine acceleration, peak a)
cruise     ``cruise``   s v
brake      T            s v -> 0
dwell      ``dwell``    0 (left out when 0: the velocity touches zero)
...        (start, cruise, brake, dwell repeated: ``stops`` stops)
start      T            0 -> s v
cruise     ``cruise``   s v
brake      T            s v -> 0, the end at rest
=========  ===========  ==============================================

With ``shape = "constant"`` the starts and brakes are ramps at the constant acceleration a
(T = v / a, a trapezoidal velocity: the acceleration steps from -a to +a at a stop without
dwell), and a run covers v^2 / a + v cruise. Each raised-cosine run covers 2 v^2 / a + v
cruise; by default the cruise makes it 10 mm
(000's sine amplitude; with one stop the two runs cover the sine's 20 mm stroke), or is 0 when
the start and the brake alone cover more. The velocity never changes sign and reaches 0 exactly
at each stop; with the raised-cosine shape the acceleration and the jerk are continuous (see
:mod:`hil.reference.smooth`), with the constant shape the acceleration steps.
"""

from __future__ import annotations

from hil.reference.smooth import SmoothProfile, build_segments
from kernel.errors import ConfigError
from kernel.params import check_integer, check_number

_OWNER = "StopsReference"

DIRECTIONS = ("positive", "negative")
SHAPES = ("raised-cosine", "constant")
DEFAULT_RUN = 0.01
"""The distance [m] of one run (start, cruise, brake) when ``cruise`` is not given."""


class StopsReference(SmoothProfile):
    """``stops`` + 1 runs in ``direction`` with a stop (and ``dwell``) between runs.

    :param peak_velocity: the cruise speed v [m/s] (> 0).
    :param acceleration: the peak acceleration a [m/s^2] of every start and brake (> 0).
    :param direction: "positive" (P2P stops) or "negative" (N2N stops).
    :param cruise: time at v [s] (>= 0); None: a run of :data:`DEFAULT_RUN`.
    :param dwell: time at rest at each stop [s] (>= 0); 0 is 000's pure P2P.
    :param stops: number of stops (integer >= 1).
    :param offset: the start position [m].
    :param shape: "raised-cosine" (smooth: the acceleration a bump of peak a) or "constant"
        (ramps at the constant acceleration a).
    """

    __slots__ = (
        "acceleration", "cruise", "direction", "dwell", "peak_velocity", "ramp_time", "shape",
    )  # fmt: skip

    def __init__(
        self,
        peak_velocity: float,
        acceleration: float,
        direction: str = "positive",
        cruise: float | None = None,
        dwell: float = 0.0,
        stops: int = 1,
        offset: float = 0.0,
        shape: str = "raised-cosine",
    ) -> None:
        v = check_number(_OWNER, "peak_velocity", peak_velocity, "m/s", above=0.0)
        a = check_number(_OWNER, "acceleration", acceleration, "m/s^2", above=0.0)
        if direction not in DIRECTIONS:
            raise ConfigError(
                _OWNER, "direction", f"one of {', '.join(DIRECTIONS)}, got {direction!r}"
            )
        if shape not in SHAPES:
            raise ConfigError(_OWNER, "shape", f"one of {', '.join(SHAPES)}, got {shape!r}")
        self.shape = shape
        ramp = v / a if shape == "constant" else 2.0 * v / a
        if cruise is None:
            cruise = max(0.0, (DEFAULT_RUN - ramp * v) / v)
        self.cruise = check_number(_OWNER, "cruise", cruise, "s", at_least=0.0)
        self.dwell = check_number(_OWNER, "dwell", dwell, "s", at_least=0.0)
        n = check_integer(_OWNER, "stops", stops, at_least=1)
        x0 = check_number(_OWNER, "offset", offset, "m")
        self.peak_velocity = v
        self.acceleration = a
        self.direction = direction
        self.ramp_time = ramp
        sv = v if direction == "positive" else -v
        steps: list[tuple[float, float, float]] = []
        for k in range(n + 1):
            steps += [(0.0, sv, a), (self.cruise, sv, a), (0.0, 0.0, a)]
            if k < n:
                steps.append((self.dwell, 0.0, a))
        super().__init__(build_segments(steps, x0, constant=shape == "constant"), x0)

    @property
    def stops(self) -> int:
        """The number of stops between runs."""
        return len(self.zero_velocity)

    @property
    def run_distance(self) -> float:
        """The distance of one run [m]: v ramp_time + v cruise."""
        v = self.peak_velocity
        return v * self.ramp_time + v * self.cruise
