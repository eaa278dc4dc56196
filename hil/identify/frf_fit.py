"""Frequency response functions: estimation (H1, closed loop), resonances, the presliding fit.

002 section 4.2 measures the z axis in closed loop: a chirp w is added to the control output,
the sensitivity S = u/w and the process sensitivity PS = e/w are estimated with 1e4-point FFTs
(Hanning window, 0.25 Hz resolution at 2500 Hz) and the plant follows as H = -PS/S. Section 6.3
measures the open-loop presliding FRF (force -> position within break-away) and fits the
linearised LuGre model 1/(m s^2 + (sigma1 + sigma2) s + sigma0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import optimize, signal

from hil.identify.errors import IdentificationError

__all__ = [
    "MAX_DELAY",
    "ClosedLoopFrf",
    "Frf",
    "PreslidingFrfFit",
    "closed_loop_plant",
    "estimate_frf",
    "fit_presliding_frf",
    "resonances",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class Frf:
    """A frequency response: frequency [Hz], complex response (output unit per input unit),
    coherence [-] (0..1) per frequency."""

    frequency: FloatArray
    response: ComplexArray
    coherence: FloatArray

    def magnitude_db(self) -> FloatArray:
        """20 log10 |H| [dB] (-inf where H = 0)."""
        with np.errstate(divide="ignore"):
            return np.asarray(20.0 * np.log10(np.abs(self.response)), dtype=float)

    def phase_deg(self) -> FloatArray:
        """The unwrapped phase of H [deg]."""
        return np.asarray(np.degrees(np.unwrap(np.angle(self.response))), dtype=float)


def _signal(values: ArrayLike, name: str, owner: str) -> FloatArray:
    a = np.asarray(values, dtype=float).ravel()
    if not np.all(np.isfinite(a)):
        raise IdentificationError(f"{owner}: {name}", "expected finite numbers")
    return a


def estimate_frf(
    excitation: ArrayLike,
    response: ArrayLike,
    rate: float,
    points: int = 10000,
    overlap: float = 0.5,
) -> Frf:
    """The H1 estimate H = S_xy / S_xx of ``response`` over ``excitation`` (sampled at ``rate``
    [Hz]) from Welch averages of ``points``-point Hanning-windowed segments overlapping by
    ``overlap``, with the magnitude-squared coherence; resolution rate / points [Hz]. The DC
    bin is left out.

    :raises IdentificationError: signals of unequal length, a record shorter than one segment,
        an excitation with no power.
    """
    owner = "estimate_frf"
    x = _signal(excitation, "excitation", owner)
    y = _signal(response, "response", owner)
    if x.size != y.size:
        raise IdentificationError(
            f"{owner}: excitation ({x.size}) and response ({y.size})", "expected equal lengths"
        )
    if not rate > 0.0:
        raise IdentificationError(f"{owner}: rate = {rate!r}", "expected a rate > 0 Hz")
    if not 0.0 <= overlap < 1.0:
        raise IdentificationError(f"{owner}: overlap = {overlap!r}", "expected 0 <= overlap < 1")
    if x.size < points:
        raise IdentificationError(
            f"{owner}: record of {x.size} samples",
            f"expected at least one segment of {points} points "
            f"({points / rate:g} s at {rate:g} Hz)",
        )
    if not float(np.ptp(x)) > 0.0:
        raise IdentificationError(f"{owner}: excitation", "has no power: expected a chirp or noise")
    options = {"fs": rate, "window": "hann", "nperseg": points, "noverlap": int(overlap * points)}
    frequency, sxy = signal.csd(x, y, **options)
    _, sxx = signal.welch(x, **options)
    _, coherence = signal.coherence(x, y, **options)
    keep = frequency > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(sxx > 0.0, sxy / np.where(sxx > 0.0, sxx, 1.0), np.nan)
    return Frf(
        np.asarray(frequency[keep], dtype=float),
        np.asarray(h[keep], dtype=complex),
        np.nan_to_num(np.asarray(coherence[keep], dtype=float)),
    )


@dataclass(frozen=True)
class ClosedLoopFrf:
    """002 section 4.2's closed-loop measurement: sensitivity S = u/w, process sensitivity
    PS = e/w and the plant H = -PS/S (its coherence the smaller of the two)."""

    sensitivity: Frf
    process_sensitivity: Frf
    plant: Frf


def closed_loop_plant(
    w: ArrayLike,
    u: ArrayLike,
    e: ArrayLike,
    rate: float,
    points: int = 10000,
    *,
    u_includes_excitation: bool = True,
) -> ClosedLoopFrf:
    """The plant's FRF from a closed-loop chirp (002 section 4.2).

    Signals sampled at ``rate`` [Hz]: w the excitation [N] added to the controller's output,
    u the plant input [N] (the controller's output plus w: the force the drive is asked for;
    with ``u_includes_excitation=False`` u is the controller's output alone and w is added
    here), e = r - y the position error [m].

    Sign convention: with u = C e + w, y = H u and e = r - y (r is the reference, its
    content uncorrelated with w), u = w / (1 + C H) and e = -H w / (1 + C H), so
    S = u/w = 1/(1 + C H), PS = e/w = -H/(1 + C H) and H = -PS/S. (With e read as y - r, or
    PS defined as y/w, the minus sign goes.)
    """
    owner = "closed_loop_plant"
    ws = _signal(w, "w", owner)
    us = _signal(u, "u", owner)
    if not u_includes_excitation and us.size == ws.size:
        us = us + ws
    s = estimate_frf(ws, us, rate, points)
    ps = estimate_frf(ws, e, rate, points)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -ps.response / s.response
    plant = Frf(s.frequency, h, np.minimum(s.coherence, ps.coherence))
    return ClosedLoopFrf(s, ps, plant)


def resonances(
    frf: Frf,
    *,
    min_frequency: float = 5.0,
    prominence_db: float = 6.0,
    min_coherence: float = 0.8,
    smoothing_bins: int = 5,
) -> list[float]:
    """Resonance frequencies [Hz] of a force -> position FRF, lowest first.

    A drive's plant is a mass line 1/(m s^2) with modes on it (002 figure 4.3: the HapticMaster
    z axis's 50 Hz structural mode, the 870 Hz torsion). On the falling mass line a lightly
    damped mode need not be a local maximum of |H|, so the peaks are looked for in
    |H| (2 pi f)^2, the FRF relative to the mass line (flat 1/m for a rigid body, a peak at a
    resonance, a dip at an anti-resonance): peaks of that magnitude [dB] (scipy's find_peaks)
    at least ``prominence_db`` above their surroundings, at or above ``min_frequency`` [Hz],
    where the coherence is at least ``min_coherence``. Magnitude and coherence are first
    averaged over ``smoothing_bins`` neighbouring bins, so that a one-bin spike of a noisy
    estimate is no resonance (a mode is 2 zeta f wide: 5 Hz at 50 Hz and zeta = 0.05). Each
    peak is refined by the vertex of a parabola fitted (least squares, dB over frequency) to
    the bins around it within 1 dB of its top, so the result is finer than the resolution and
    robust to noise. For a mode of damping ratio zeta the mass-line-relative peak sits
    1/sqrt(1 - 2 zeta^2) above the natural frequency (0.25 % at zeta = 0.05).
    """
    f = frf.frequency
    keep = f >= min_frequency
    if np.count_nonzero(keep) < 3:
        return []
    fk = f[keep]
    with np.errstate(divide="ignore", invalid="ignore"):
        raw = 20.0 * np.log10(np.abs(frf.response[keep]) * (2.0 * np.pi * fk) ** 2)
    finite = np.isfinite(raw)
    if not finite.any():
        return []
    raw = np.where(finite, raw, float(raw[finite].min()))
    level = _smooth(raw, smoothing_bins)
    coherence = _smooth(frf.coherence[keep], smoothing_bins)
    peaks, _ = signal.find_peaks(level, prominence=prominence_db)
    return [_vertex(fk, level, p) for p in peaks.tolist() if coherence[p] >= min_coherence]


def _smooth(values: FloatArray, bins: int) -> FloatArray:
    """The running mean over ``bins`` neighbours (edges: the mean of what there is)."""
    if bins <= 1:
        return values
    kernel = np.ones(bins)
    total = np.convolve(values, kernel, mode="same")
    count = np.convolve(np.ones_like(values), kernel, mode="same")
    return np.asarray(total / count, dtype=float)


def _vertex(frequency: FloatArray, level: FloatArray, peak: int) -> float:
    """The vertex of a parabola fitted to the bins around ``peak`` within 1 dB of it (at most
    50 bins each side), or the peak's own frequency if that is not a maximum."""
    top = level[peak] - 1.0
    lo = peak
    while lo > 0 and peak - lo < 50 and level[lo - 1] >= top:
        lo -= 1
    hi = peak
    while hi < level.size - 1 and hi - peak < 50 and level[hi + 1] >= top:
        hi += 1
    if hi - lo < 2:
        return float(frequency[peak])
    f = frequency[lo : hi + 1]
    centre = float(frequency[peak])
    a, b, _ = np.polyfit(f - centre, level[lo : hi + 1], 2)
    if not a < 0.0:
        return centre
    return float(np.clip(centre - b / (2.0 * a), f[0], f[-1]))


@dataclass(frozen=True)
class PreslidingFrfFit:
    """1/(m s^2 + c s + k) fitted to an open-loop presliding FRF: mass m [kg], damping
    c = sigma1 + sigma2 [N s/m], stiffness k = sigma0 [N/m], residual: RMS relative complex
    error |H_model - H| / |H| over the frequencies used [-], frequencies_used, delay: the pure
    delay [s] taken out of the measurement first (given or fitted)."""

    mass: float
    damping: float
    stiffness: float
    residual: float
    frequencies_used: int
    delay: float = 0.0

    def response(self, frequency: ArrayLike) -> ComplexArray:
        """The model's H(j 2 pi f) [m/N] at ``frequency`` [Hz] (without the delay)."""
        s = 2j * np.pi * np.asarray(frequency, dtype=float)
        return np.asarray(1.0 / (self.mass * s**2 + self.damping * s + self.stiffness))

    def measured_response(self, frequency: ArrayLike) -> ComplexArray:
        """The model as the measurement sees it, with the delay: H(j 2 pi f) e^(-j 2 pi f delay)
        [m/N] at ``frequency`` [Hz]."""
        f = np.asarray(frequency, dtype=float)
        return np.asarray(self.response(f) * np.exp(-2j * np.pi * f * self.delay))


MAX_DELAY = 4e-3
"""s: the longest measurement delay :func:`fit_presliding_frf` looks for (10 cycles at 2500 Hz:
a drive's hold, its current loop and a PDO cycle or two)."""


def fit_presliding_frf(
    frf: Frf,
    *,
    band: tuple[float, float] | None = None,
    mass: float | None = None,
    min_coherence: float = 0.8,
    delay: float | None = 0.0,
) -> PreslidingFrfFit:
    """Fit 1/(m s^2 + c s + k) to a force -> position FRF (002 section 6.3).

    Over the frequencies in ``band`` [Hz] (default: all) with coherence >= ``min_coherence``.
    Levy's linear method with the measured |H| as weight: 1/H is linear in (m, c, k), and
    minimising sum |1 - H (k - m w^2 + j c w)|^2 is the least-squares fit of the *relative*
    error of H (about the error in log-magnitude and phase), so the stiffness line, the mass
    line and the resonance weigh alike. ``mass`` [kg] fixes m (then c and k are fitted).
    ``delay`` [s]: a pure delay of the measurement taken out first (H e^(j w delay)); None
    fits it, within 0..:data:`MAX_DELAY`, as the one with the smallest residual (identifiable
    when the band spans the resonance and above it; below it a delay and the damping look
    alike). A delay left in biases the damping (low over the resonance, high below it): a
    sampled record of a force held over each period (zero-order hold) lags half a period,
    1/(2 rate), and a drive adds its own.

    :raises IdentificationError: too few coherent frequencies in the band, or a fit with a
        parameter <= 0 (the FRF is not a mass-spring-damper).
    """
    owner = "fit_presliding_frf"
    f = frf.frequency
    use = (frf.coherence >= min_coherence) & np.isfinite(frf.response) & (f > 0.0)
    if band is not None:
        lo, hi = band
        if not 0.0 <= lo < hi:
            raise IdentificationError(f"{owner}: band = {band!r}", "expected 0 <= low < high Hz")
        use &= (f >= lo) & (f <= hi)
    needed = 3 if mass is None else 2
    if np.count_nonzero(use) < needed:
        where = "" if band is None else f" in {band[0]:g}..{band[1]:g} Hz"
        raise IdentificationError(
            f"{owner}: {np.count_nonzero(use)} frequencies{where} with coherence >= "
            f"{min_coherence:g}",
            f"expected at least {needed}",
        )
    fu, hu = f[use], frf.response[use]
    if delay is None:
        delay = _best_delay(fu, hu, mass)
    m, damping, stiffness, residual = _levy(fu, hu, mass, delay)
    if not (stiffness > 0.0 and damping > 0.0 and m > 0.0):
        raise IdentificationError(
            f"{owner}: fit m = {m:.4g} kg, c = {damping:.4g} N s/m, k = {stiffness:.4g} N/m, "
            f"delay {delay * 1e3:.3g} ms",
            "expected all > 0: the FRF does not look like 1/(m s^2 + c s + k) in this band",
        )
    return PreslidingFrfFit(m, damping, stiffness, residual, int(fu.size), float(delay))


def _levy(
    f: FloatArray, response: ComplexArray, mass: float | None, delay: float
) -> tuple[float, float, float, float]:
    """Levy's fit at one ``delay`` [s]: m, c, k and the RMS relative complex error."""
    omega = 2.0 * np.pi * f
    h = response * np.exp(1j * omega * delay)
    # H (k - m w^2 + j c w) = 1: columns for k, c, m (H times d(1/H)/dparameter)
    columns = [h, 1j * omega * h]
    rhs = np.ones_like(h)
    if mass is None:
        columns.append(-(omega**2) * h)
    else:
        rhs = rhs + mass * omega**2 * h
    a = np.column_stack(columns)
    real_a = np.concatenate([a.real, a.imag])
    real_b = np.concatenate([rhs.real, rhs.imag])
    scale = np.abs(real_a).max(axis=0)
    solution, *_ = np.linalg.lstsq(real_a / scale, real_b, rcond=None)
    solution = solution / scale
    stiffness, damping = float(solution[0]), float(solution[1])
    m = float(solution[2]) if mass is None else float(mass)
    model = 1.0 / (m * (1j * omega) ** 2 + damping * 1j * omega + stiffness)
    residual = float(np.sqrt(np.mean(np.abs(model - h) ** 2 / np.abs(h) ** 2)))
    return m, damping, stiffness, residual


def _best_delay(f: FloatArray, response: ComplexArray, mass: float | None) -> float:
    """The delay [s] in 0..:data:`MAX_DELAY` whose Levy fit has the smallest residual: the best
    of a grid of 81, refined by a bounded scalar search between its neighbours."""
    grid = np.linspace(0.0, MAX_DELAY, 81)

    def cost(d: float) -> float:
        return _levy(f, response, mass, d)[3]

    costs = [cost(float(d)) for d in grid]
    best = int(np.argmin(costs))
    lo, hi = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    found = optimize.minimize_scalar(
        cost, bounds=(float(lo), float(hi)), method="bounded", options={"xatol": 1e-8}
    )
    return float(found.x) if found.fun <= costs[best] else float(grid[best])
