"""Position-dependent friction for the ground truth: a multiplicative scale s(x) of the force.

002 (Fig. 5.2, section 5.1-5.2) finds that friction depends on the lead-screw position through a
misalignment that loads the nut sideways towards the ends of the screw (so experiments were kept
within x in [-0.10, 0.15] m), and that break-away forces vary irregularly with position,
35-45 N around Fs = 43 N. The profile models both:

    s(x) = max(0.5, 1 + trend(x) + irregular(x))

    trend(x)     = (trend / 2) xi + trend_quadratic (xi^2 - 1/3),
                   xi = (x - centre) / half-stroke clamped to [-1, 1]   (constant beyond the stroke)
    irregular(x) = c0 + sum_n a_n cos(k_n x + phi_n)

``trend`` is the relative change of the scale over the stroke, s(x_max) - s(x_min)
(misalignment loading the nut towards one end); ``trend_quadratic`` the relative rise of both
ends above the centre (written with zero mean over the stroke).

The irregular part is a random Fourier series in position: wavelengths 2 pi / k_n drawn
log-uniformly in [shortest_wavelength, longest_wavelength], phases uniform, amplitudes growing
like sqrt(wavelength). It is shifted to zero mean over the stroke and scaled so that its
peak-to-peak value over the stroke is exactly ``spread`` (relative; 10/43 reproduces 002's
35-45 N break-away band at Fs = 43 N).

Everything random is drawn once, at construction, from numpy.random.default_rng(seed).
``scale`` is pure and uses only plain floats: inside the stroke (plus one longest wavelength on
each side) the irregular part comes from a precomputed cubic Hermite table (cell
shortest_wavelength / 32, error < 1e-5 of the spread), outside it from
the series itself (``irregular_exact``).

The plant applies F_true = s(x) model.step(v, dt).
"""

from __future__ import annotations

import math

import numpy as np

from kernel.errors import ModelError

_COS = math.cos

MIN_SCALE = 0.5
"""Lower bound of s(x) [-]."""

HAPTICMASTER_STROKE = (-0.10, 0.15)
"""The stroke [m] over which 002 measured (and kept its experiments)."""

HAPTICMASTER_SPREAD = 10.0 / 43.0
"""002's break-away band, (45 - 35) N around Fs = 43 N, as a relative peak-to-peak spread."""


class FrictionProfile:
    """A seeded multiplicative friction scale s(x) [-] over the position x [m].

    spread: peak-to-peak of the irregular part over the stroke [-] (0 <= spread < 1);
    trend: relative change over the stroke, s(x_max) - s(x_min) [-] (|trend| < 1);
    trend_quadratic: relative rise of the stroke ends above the centre [-] (|.| < 0.5);
    stroke: (x_min, x_max) [m] over which spread is met and the trend is defined;
    shortest_wavelength, longest_wavelength: range of the irregular wavelengths [m]
    (0 < shortest <= longest); modes: number of Fourier components (>= 1 when spread > 0);
    seed: integer seed of numpy.random.default_rng, used only here.
    """

    __slots__ = (
        "_c0",
        "_c1",
        "_c2",
        "_c3",
        "_cells",
        "_centre",
        "_inv_h",
        "_inv_half",
        "_lin",
        "_modes",
        "_offset",
        "_t0",
        "_uniform",
        "longest_wavelength",
        "modes",
        "seed",
        "shortest_wavelength",
        "spread",
        "stroke",
        "trend",
        "trend_quadratic",
    )

    def __init__(
        self,
        *,
        spread: float = HAPTICMASTER_SPREAD,
        trend: float = 0.0,
        trend_quadratic: float = 0.0,
        stroke: tuple[float, float] = HAPTICMASTER_STROKE,
        shortest_wavelength: float = 5e-3,
        longest_wavelength: float = 50e-3,
        modes: int = 16,
        seed: int = 0,
    ) -> None:
        if not 0.0 <= spread < 1.0:
            raise ModelError(f"FrictionProfile: spread must be in [0, 1), got {spread!r}")
        if not abs(trend) < 1.0:
            raise ModelError(f"FrictionProfile: trend must be in (-1, 1), got {trend!r}")
        if not abs(trend_quadratic) < 0.5:
            raise ModelError(
                f"FrictionProfile: trend_quadratic must be in (-0.5, 0.5), got {trend_quadratic!r}"
            )
        x_min, x_max = (float(v) for v in stroke)
        if not (math.isfinite(x_min) and math.isfinite(x_max) and x_min < x_max):
            raise ModelError(
                f"FrictionProfile: stroke must be finite with x_min < x_max, got {stroke!r}"
            )
        if not (0.0 < shortest_wavelength <= longest_wavelength) or math.isinf(longest_wavelength):
            raise ModelError(
                "FrictionProfile: shortest_wavelength and longest_wavelength must satisfy "
                f"0 < shortest_wavelength <= longest_wavelength < inf, got "
                f"{shortest_wavelength!r}, {longest_wavelength!r}"
            )
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
            raise ModelError(f"FrictionProfile: seed must be an integer, got {seed!r}")
        if isinstance(modes, bool) or not isinstance(modes, int | np.integer) or modes < 0:
            raise ModelError(f"FrictionProfile: modes must be an integer >= 0, got {modes!r}")
        if spread > 0.0 and modes < 1:
            raise ModelError("FrictionProfile: modes must be >= 1 when spread > 0")
        self.spread = float(spread)
        self.trend = float(trend)
        self.trend_quadratic = float(trend_quadratic)
        self.stroke = (x_min, x_max)
        self.shortest_wavelength = float(shortest_wavelength)
        self.longest_wavelength = float(longest_wavelength)
        self.modes = int(modes)
        self.seed = int(seed)
        self._lin = 0.5 * self.trend
        self._centre = 0.5 * (x_min + x_max)
        self._inv_half = 2.0 / (x_max - x_min)
        self._modes: tuple[tuple[float, float, float], ...] = ()
        self._offset = 0.0
        self._c0: list[float] = []
        self._c1: list[float] = []
        self._c2: list[float] = []
        self._c3: list[float] = []
        self._cells = 0
        self._t0 = x_min
        self._inv_h = 1.0
        if self.spread > 0.0:
            self._draw_modes()
            self._tabulate()
        self._uniform = not self._modes and self.trend == 0.0 and self.trend_quadratic == 0.0

    def _draw_modes(self) -> None:
        rng = np.random.default_rng(self.seed)
        n = self.modes
        lam = np.exp(
            rng.uniform(
                math.log(self.shortest_wavelength), math.log(self.longest_wavelength), size=n
            )
        )
        phase = rng.uniform(0.0, 2.0 * math.pi, size=n)
        weight = np.sqrt(lam / self.longest_wavelength) * rng.uniform(0.5, 1.0, size=n)
        k = 2.0 * math.pi / lam
        x_min, x_max = self.stroke
        points = max(2001, math.ceil(40.0 * (x_max - x_min) / self.shortest_wavelength) + 1)
        grid = np.linspace(x_min, x_max, points)
        raw = np.cos(np.outer(grid, k) + phase) @ weight
        ptp = float(raw.max() - raw.min())
        if not ptp > 0.0:  # pragma: no cover - needs a degenerate draw
            raise ModelError("FrictionProfile: the drawn irregular part is flat; change the seed")
        gain = self.spread / ptp
        # The grid mean approximates the stroke average; the span is met exactly on the grid.
        self._offset = -gain * float(raw.mean())
        self._modes = tuple(
            (float(gain * w), float(kk), float(p))
            for w, kk, p in zip(weight, k, phase, strict=True)
        )

    def _tabulate(self) -> None:
        """Cubic Hermite table of the irregular part over the stroke plus one longest wavelength
        on each side, cell h = shortest_wavelength / 32 (error below 1e-5 of the spread)."""
        x_min, x_max = self.stroke
        lo = x_min - self.longest_wavelength
        hi = x_max + self.longest_wavelength
        h = self.shortest_wavelength / 32.0
        cells = math.ceil((hi - lo) / h)
        nodes = lo + h * np.arange(cells + 1)
        a = np.array([m[0] for m in self._modes])
        k = np.array([m[1] for m in self._modes])
        p = np.array([m[2] for m in self._modes])
        arg = np.outer(nodes, k) + p
        f = np.cos(arg) @ a + self._offset
        df = -(np.sin(arg) @ (a * k)) * h  # derivative per cell length
        f0, f1, d0, d1 = f[:-1], f[1:], df[:-1], df[1:]
        self._c0 = [float(v) for v in f0]
        self._c1 = [float(v) for v in d0]
        self._c2 = [float(v) for v in 3.0 * (f1 - f0) - 2.0 * d0 - d1]
        self._c3 = [float(v) for v in 2.0 * (f0 - f1) + d0 + d1]
        self._cells = int(cells)
        self._t0 = float(lo)
        self._inv_h = 1.0 / h

    @classmethod
    def uniform(cls) -> FrictionProfile:
        """The neutral profile, s(x) = 1 everywhere."""
        return cls(spread=0.0, trend=0.0, trend_quadratic=0.0, modes=0)

    @property
    def is_uniform(self) -> bool:
        """True when s(x) = 1 identically."""
        return self._uniform

    @property
    def max_scale(self) -> float:
        """An upper bound of s(x) over all x [-]: the trend's maximum plus offset + sum |a_n|
        (the supremum of the irregular series over the whole line, since the wavenumbers are
        incommensurate); use it to bound stiffness and damping of F_true = s(x) F."""
        lin = abs(self._lin)
        q = self.trend_quadratic
        # trend on xi in [-1, 1]: lin |xi| + q (xi^2 - 1/3) is maximal at xi = +-1 or at the
        # vertex xi = lin / (-2 q) when q < 0
        best = lin + q * (2.0 / 3.0)
        if q < 0.0 and lin < -2.0 * q:
            xi = lin / (-2.0 * q)
            best = max(best, lin * xi + q * (xi * xi - 1.0 / 3.0))
        best = max(best, -q / 3.0)
        irregular = self._offset + math.fsum(abs(a) for a, _, _ in self._modes)
        return max(MIN_SCALE, 1.0 + best + irregular)

    def trend_part(self, x: float) -> float:
        """The smooth trend part [-] at x [m]."""
        xi = (x - self._centre) * self._inv_half
        if xi > 1.0:
            xi = 1.0
        elif xi < -1.0:
            xi = -1.0
        return self._lin * xi + self.trend_quadratic * (xi * xi - 1.0 / 3.0)

    def irregular_exact(self, x: float) -> float:
        """The irregular part [-] at x [m] summed from its Fourier series (zero mean and
        peak-to-peak ``spread`` over the stroke)."""
        total = self._offset
        for a, k, p in self._modes:
            total += a * _COS(k * x + p)
        return total

    def irregular(self, x: float) -> float:
        """The irregular part [-] at x [m], from the table (the series outside it)."""
        if not self._modes:
            return 0.0
        u = (x - self._t0) * self._inv_h
        i = int(u) if u >= 0.0 else -1
        if i >= self._cells or i < 0:
            return self.irregular_exact(x)
        u -= i
        return self._c0[i] + u * (self._c1[i] + u * (self._c2[i] + u * self._c3[i]))

    def scale(self, x: float) -> float:
        """The friction scale s(x) >= 0.5 [-] at the position x [m]."""
        if self._uniform:
            return 1.0
        xi = (x - self._centre) * self._inv_half
        if xi > 1.0:
            xi = 1.0
        elif xi < -1.0:
            xi = -1.0
        s = 1.0 + self._lin * xi + self.trend_quadratic * (xi * xi - 1.0 / 3.0)
        if self._cells:
            u = (x - self._t0) * self._inv_h
            i = int(u) if u >= 0.0 else -1
            if 0 <= i < self._cells:
                u -= i
                s += self._c0[i] + u * (self._c1[i] + u * (self._c2[i] + u * self._c3[i]))
            else:
                s += self.irregular_exact(x)
        return s if s > MIN_SCALE else MIN_SCALE

    __call__ = scale
